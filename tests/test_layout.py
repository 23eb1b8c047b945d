"""The package's layout rules, checked on its source: no import cycles, imports at the top, no
private names across modules, errors in errors.py, the mathematics free of Drake's systems."""

from __future__ import annotations

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "cdpr_drake"
OPTIONAL = {"ezdxf"}  # optional dependencies (extras) may be imported where they are used
# The console script imports the command line only after it has installed its signal handlers.
DEFERRED = {"cdpr_drake.__main__"}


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
    """A private name (``_x``) stays in its module. A private module (``statics/_tension_kernels``, the
    compiled kernels) is imported by the core's parts and by the tests and benchmarks that check and
    time it, never by the systems or anything above them."""
    found = []
    for path in (ROOT / where).rglob("*.py"):
        importer = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        may_use_private_modules = where != "cdpr_drake" or _part(importer) in CORE
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            modules: list[str] = []
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("cdpr_drake"):
                names = [a.name for a in node.names if f"{node.module}.{a.name}" not in MODULES]
                modules = [node.module] + [f"{node.module}.{a.name}" for a in node.names if a.name not in names]
                private = [name for name in names if name.startswith("_")]
                if private:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.module} {private}")
            if isinstance(node, ast.Import):
                modules = [a.name for a in node.names if a.name.startswith("cdpr_drake")]
            for module in modules:
                if any(part.startswith("_") for part in module.split(".")[1:]) and module not in DEFERRED:
                    if not may_use_private_modules:
                        found.append(f"{path.relative_to(ROOT)}:{node.lineno} {module}")
    assert not found, f"private names used across modules: {found}"


def test_error_classes_live_in_errors_py():
    elsewhere = [
        f"{name}.{node.name}"
        for name, tree in MODULES.items()
        if name != "cdpr_drake.common.errors"
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef) and node.name.endswith("Error")
    ]
    assert not elsewhere, f"error classes outside errors.py: {elsewhere}"


# The parts of the package, lowest first, each a subpackage (or module) of cdpr_drake: a module may import
# its own part and the parts before it, never one after. The core (common .. views) is the mathematics and
# what it stands on, with no Diagram in it; docs/architecture.md has a paragraph for each part, and
# test_the_architecture_map_matches_the_parts checks it against this table.
PARTS = (
    ("common", ("cdpr_drake.common",)),
    ("model", ("cdpr_drake.model",)),
    ("kinematics", ("cdpr_drake.kinematics",)),
    ("statics", ("cdpr_drake.statics",)),
    ("cables", ("cdpr_drake.cables",)),
    ("control", ("cdpr_drake.control",)),
    ("planning", ("cdpr_drake.planning",)),
    ("settings", ("cdpr_drake.settings",)),
    ("calibration", ("cdpr_drake.calibration",)),
    ("construction", ("cdpr_drake.construction",)),
    ("views", ("cdpr_drake.views",)),
    ("api", ("cdpr_drake",)),  # the package's own names, re-exported from the core
    ("systems", ("cdpr_drake.systems",)),
    ("diagrams", ("cdpr_drake.diagrams",)),
    ("experiments", ("cdpr_drake.experiments",)),
    ("jobs", ("cdpr_drake.jobs",)),
    ("face", ("cdpr_drake.cli", "cdpr_drake.__main__")),
    ("testing", ("cdpr_drake.testing",)),
)
CORE = {name for name, _ in PARTS[: [n for n, _ in PARTS].index("api")]}
SKIPS_FORBIDDEN = {("face", "systems")}  # the command line reaches the systems through the jobs and diagrams
# lcm-gen's output is data (message types), imported by the hardware interface.
GENERATED = "cdpr_drake.lcmtypes"


def _part(module: str) -> str | None:
    for name, prefixes in PARTS:
        if any(module == p or (p != "cdpr_drake" and module.startswith(p + ".")) for p in prefixes):
            return name
    return None


def _rank(module: str) -> int:
    return [name for name, _ in PARTS].index(_part(module))


def test_every_module_belongs_to_a_part():
    loose = [name for name in MODULES if _part(name) is None and not name.startswith(GENERATED)]
    assert not loose, f"modules outside every part (place them in one, see docs/architecture.md): {loose}"


def test_every_import_goes_down_the_parts():
    wrong = []
    for name, tree in MODULES.items():
        if name.startswith(GENERATED):
            continue
        for node in ast.walk(tree):
            for target in _imported(node, name):
                if not target.startswith("cdpr_drake.") or target.startswith(GENERATED):
                    continue
                while target not in MODULES and "." in target:
                    target = target.rpartition(".")[0]
                if target not in MODULES or target == "cdpr_drake":
                    continue
                low, high = _rank(target), _rank(name)
                pair = (_part(name), _part(target))
                if low > high or pair in SKIPS_FORBIDDEN:
                    wrong.append(f"{name} ({pair[0]}) imports {target} ({pair[1]})")
    assert not wrong, "\n".join(sorted(set(wrong)))


def test_the_core_does_not_depend_on_drake_systems():
    """The mathematics builds no Diagram, LeafSystem or Simulator: every module of the core's parts."""
    offenders = []
    for name, tree in MODULES.items():
        if _part(name) not in CORE:
            continue
        for node in ast.walk(tree):
            for target in _imported(node, name):
                if target.startswith(("pydrake.systems", "pydrake.multibody.plant", "pydrake.visualization")):
                    offenders.append(f"{name}: {target}")
    assert not offenders, offenders


def test_the_architecture_map_matches_the_parts():
    """docs/architecture.md has one section per part, in this order, naming the packages it covers."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    headings = re.findall(r"^### `?([a-z_]+)`?", text, flags=re.M)
    assert headings == [name for name, _ in PARTS], headings
    for name, prefixes in PARTS:
        section = text.split(f"### {name}", 1)[1].split("\n### ", 1)[0]
        for prefix in prefixes:
            where = prefix.replace(".", "/") + ("" if prefix in ("cdpr_drake.cli", "cdpr_drake.__main__") else "/")
            if prefix == "cdpr_drake":
                where = "cdpr_drake/__init__.py"
            elif prefix in ("cdpr_drake.cli", "cdpr_drake.__main__"):
                where += ".py"
            assert where in section, f"docs/architecture.md, part {name}: name {where}"
        for module in MODULES:
            if _part(module) == name and module.count(".") >= 2 and not module.rpartition(".")[2].startswith("_"):
                short = module.rpartition(".")[2]
                assert f"`{short}`" in section, f"docs/architecture.md, part {name}: say what `{short}` holds"
