"""The package's layout rules, checked on its source: no import cycles, imports at the top, no
private names across modules, errors in errors.py, the mathematics free of Drake's systems."""

from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "cdpr_drake"
OPTIONAL = {"ezdxf"}  # optional dependencies (extras) may be imported where they are used
# The console script imports the command line only after it has installed its signal handlers.
DEFERRED = {"cdpr_drake.__main__"}
# The mathematics: no Diagram, no LeafSystem, no Simulator.
MATHEMATICS = {
    "calibration",
    "cable_model",
    "catenary",
    "conditioning",
    "control_design",
    "faults",
    "random_robot",
    "robot_io",
    "sag",
    "sim_config",
    "waypoints",
    "winch_sizing",
    "feedforward",
    "kinematics",
    "kernels",
    "payload",
    "pose",
    "robot",
    "statics",
    "trajectory",
    "trajectory_check",
    "workspace",
    "workspace_kernels",
}


def _modules() -> dict[str, ast.Module]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = ast.parse(path.read_text(), str(path))
    return out


MODULES = _modules()


def _imported(node: ast.AST, module: str) -> list[str]:
    """The cdpr_drake modules (or names) an import statement brings in."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom) and node.module:
        base = node.module
        return [base] + [f"{base}.{a.name}" for a in node.names]
    return []


def _top_level_imports(tree: ast.Module) -> list[ast.stmt]:
    return [n for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)]


def test_no_import_cycles():
    graph: dict[str, set[str]] = {}
    for name, tree in MODULES.items():
        deps = set()
        for node in _top_level_imports(tree):
            for target in _imported(node, name):
                while target and target not in MODULES:
                    target = target.rpartition(".")[0]
                if target and target != name and not name.startswith(target + "."):
                    deps.add(target)
        graph[name] = deps
    # Packages import their children: an edge from a package to its submodule is not a cycle back.
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for dep in sorted(graph[node]):
            if dep.startswith(node + "."):
                continue
            if state.get(dep) == 1:
                cycles.append(path[path.index(dep) :] + [dep] if dep in path else [node, dep])
            elif dep not in state:
                visit(dep, path + [dep])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, f"import cycles: {cycles}"


def test_imports_are_at_the_top_except_optional_dependencies():
    local = []
    for name, tree in MODULES.items():
        if name in DEFERRED:
            continue
        top = set(map(id, _top_level_imports(tree)))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom) and id(node) not in top:
                roots = {t.split(".")[0] for t in _imported(node, name)}
                if isinstance(node, ast.ImportFrom) and node.module == "__future__":
                    continue
                if not roots <= OPTIONAL and not _under_type_checking(tree, node):
                    local.append(f"{name}:{node.lineno}")
    assert not local, f"function-local imports: {local}"


def _under_type_checking(tree: ast.Module, target: ast.AST) -> bool:
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            if any(child is target for child in ast.walk(node)):
                return True
    return False


@pytest.mark.parametrize("where", ["cdpr_drake", "tests", "benchmarks"])
def test_no_private_name_is_used_across_modules(where):
    found = []
    for path in (ROOT / where).rglob("*.py"):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("cdpr_drake"):
                private = [a.name for a in node.names if a.name.startswith("_")]
                if private or any(part.startswith("_") for part in node.module.split(".")):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.module} {private}")
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("cdpr_drake") and any(p.startswith("_") for p in a.name.split(".")):
                        found.append(f"{path.relative_to(ROOT)}:{node.lineno} {a.name}")
    assert not found, f"private names used across modules: {found}"


def test_error_classes_live_in_errors_py():
    elsewhere = [
        f"{name}.{node.name}"
        for name, tree in MODULES.items()
        if name != "cdpr_drake.errors"
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef) and node.name.endswith("Error")
    ]
    assert not elsewhere, f"error classes outside errors.py: {elsewhere}"


def test_the_mathematics_does_not_depend_on_drake_systems():
    offenders = []
    for short in MATHEMATICS:
        tree = MODULES[f"cdpr_drake.{short}"]
        for node in ast.walk(tree):
            for target in _imported(node, short):
                if target.startswith(
                    ("pydrake.systems", "cdpr_drake.systems", "cdpr_drake.diagrams", "cdpr_drake.jobs")
                ):
                    offenders.append(f"{short}: {target}")
    assert not offenders, offenders


# The layers, lowest first, each a package prefix: a module may import its own layer and those below.
# Everything in cdpr_drake/ not under a later prefix is the core (the mathematics, the model, the inputs,
# the plots and the Meshcat scene); cdpr_drake.testing is above all and nothing else imports it.
LAYERS = (
    ("core", ()),
    ("systems", ("cdpr_drake.systems",)),
    ("diagrams", ("cdpr_drake.diagrams",)),
    ("experiments", ("cdpr_drake.experiments",)),
    ("jobs", ("cdpr_drake.jobs",)),
    ("face", ("cdpr_drake.cli", "cdpr_drake.__main__")),
    ("testing", ("cdpr_drake.testing",)),
)
SKIPS_FORBIDDEN = {("face", "systems")}  # the command line reaches the systems through the jobs and diagrams


def _layer(module: str) -> int:
    found = 0
    for rank, (_, prefixes) in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            found = rank
    return found


def test_every_import_goes_down_the_layers():
    wrong = []
    for name, tree in MODULES.items():
        for node in ast.walk(tree):
            for target in _imported(node, name):
                if not target.startswith("cdpr_drake."):
                    continue
                while target not in MODULES and "." in target:
                    target = target.rpartition(".")[0]
                if target not in MODULES or target == "cdpr_drake":
                    continue
                low, high = _layer(target), _layer(name)
                pair = (LAYERS[high][0], LAYERS[low][0])
                if low > high or pair in SKIPS_FORBIDDEN:
                    wrong.append(f"{name} ({pair[0]}) imports {target} ({pair[1]})")
    assert not wrong, "\n".join(sorted(set(wrong)))
