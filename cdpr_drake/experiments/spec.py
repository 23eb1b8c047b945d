"""A sweep's specification: a job kind, a robot, parameters on a grid or drawn, a base seed.

A spec file (YAML, read by the strict loader of :mod:`cdpr_drake.common.input_checks`)::

    name: tracking_mc               # optional; default: the file's stem
    job: simulate                   # simulate | calibrate | workspace | build | module:function | file.py:function
    robot: seed                     # a preset or a robot file
    seed: 0                         # the base seed
    runs: 200                       # draws per grid point (default 1)
    vary:
      ea_error: {uniform: [-0.2, 0.2]}
      encoder_noise: {uniform: [0.0, 2.0e-4]}
      kp: [0.3, 0.5, 0.8]           # a list is a grid axis
    fixed: {coulomb_friction: true} # the same for every run (optional)
    metrics: [rms_position_error_m, max_position_error_m, slack_events, min_tension_n]

The runs are the grid's points (the product of the list axes, in the file's
order) times ``runs`` draws each; run ``k`` is grid point ``k // runs``, draw
``k % runs``. Each run's seed is derived from the base seed and ``k`` alone
(:func:`run_seed`), and each drawn parameter comes from its own stream of that
seed, so a run is repeated alone with :meth:`SweepSpec.run` and adding a
parameter does not change the others' draws. File names in a spec (a robot
file, ``waypoints``, ``plan``, a ``file.py:function`` job) are relative to the
spec file's folder.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import ConfigError, ExperimentError
from cdpr_drake.experiments.kinds import BUILT_IN, JobKind, job_kind
from cdpr_drake.model.presets import PRESETS
from cdpr_drake.settings.simulation import FLAT_KEYS, SimulationConfig, renamed_key, setting_paths, with_settings

DISTRIBUTIONS = {
    "uniform": "[low, high]: uniform between the two",
    "loguniform": "[low, high]: log-uniform between the two (both > 0)",
    "normal": "[mean, std]: Gaussian",
    "integers": "[low, high]: a whole number, both ends included",
    "choice": "[a, b, ...]: one of the values, each as likely",
    "linspace": "[start, stop, count]: a grid axis of evenly spaced numbers",
}
"""The forms a varied parameter takes besides a list (a grid axis); ``linspace`` is a grid axis too."""

MAX_RUNS = 1_000_000
"""More runs than this is a typo in ``runs`` or an exploding grid."""

RESERVED_COLUMNS = ("run_id", "seed", "wall_seconds", "worker", "error")
"""The columns of every results table besides the parameters and the metrics."""

_KEYS = {"name", "job", "robot", "seed", "runs", "vary", "fixed", "metrics", "description"}
_MAX_SEED = 2**32 - 1


@dataclass(frozen=True)
class Distribution:
    """A parameter drawn per run: ``kind`` one of :data:`DISTRIBUTIONS` (not linspace), its ``args``."""

    kind: str
    args: tuple

    def draw(self, rng: np.random.Generator) -> Any:
        a = self.args
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.kind == "integers":
            return int(rng.integers(a[0], a[1], endpoint=True))
        return a[int(rng.integers(len(a)))]  # choice


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its index, its seed and its parameters (grid, drawn and fixed)."""

    run_id: int
    seed: int
    params: dict


@dataclass(frozen=True)
class SweepSpec:
    """A sweep (see the module docstring). ``grid``: (name, values) axes in order; ``draws``: (name,
    distribution); ``fixed``: (name, value); ``metrics``: the columns the job's results fill."""

    job: str
    robot: str = "seed"
    seed: int = 0
    runs: int = 1
    grid: tuple[tuple[str, tuple], ...] = ()
    draws: tuple[tuple[str, Distribution], ...] = ()
    fixed: tuple[tuple[str, Any], ...] = ()
    metrics: tuple[str, ...] = ()
    name: str = "sweep"
    description: str = ""
    folder: str = field(default=".", compare=False)

    @property
    def kind(self) -> JobKind:
        return job_kind(self.job, self.folder)

    @property
    def grid_points(self) -> int:
        return math.prod(len(values) for _, values in self.grid)

    @property
    def total_runs(self) -> int:
        return self.grid_points * self.runs

    @property
    def varied(self) -> tuple[str, ...]:
        """The names of the parameters that change from run to run (grid axes, then drawn)."""
        return tuple(name for name, _ in self.grid) + tuple(name for name, _ in self.draws)

    def replace(self, **changes) -> SweepSpec:
        """A copy with fields changed (``runs=8`` for a quick look); checked like a loaded spec."""
        data = self.to_dict()
        data.update(changes)
        return spec_from_dict(data, self.folder, self.name)

    def run(self, run_id: int) -> Run:
        """Run ``run_id`` (0 .. total_runs - 1): its seed and parameters, from the spec alone."""
        if not 0 <= run_id < self.total_runs:
            raise ExperimentError(f"run {run_id}: the sweep '{self.name}' has runs 0 .. {self.total_runs - 1}")
        seed = run_seed(self.seed, run_id)
        point = run_id // self.runs
        params: dict[str, Any] = {}
        sizes = [len(values) for _, values in self.grid]
        for (name, values), index in zip(self.grid, _unravel(point, sizes), strict=True):
            params[name] = values[index]
        for name, dist in self.draws:
            params[name] = dist.draw(np.random.default_rng([seed, 0, zlib.crc32(name.encode())]))
        params.update(self.fixed)
        return Run(run_id, seed, params)

    def to_dict(self) -> dict:
        """The spec as the mapping of a spec file (for ``replace`` and the output folder's sweep.json)."""
        vary: dict[str, Any] = {name: list(values) for name, values in self.grid}
        vary.update({name: {d.kind: list(d.args)} for name, d in self.draws})
        return {
            "name": self.name,
            "description": self.description,
            "job": self.job,
            "robot": self.robot,
            "seed": self.seed,
            "runs": self.runs,
            "vary": vary,
            "fixed": dict(self.fixed),
            "metrics": list(self.metrics),
        }

    def fingerprint(self) -> str:
        """What makes two specs give the same table (not the name or the description): canonical JSON."""
        data = self.to_dict()
        del data["name"], data["description"]
        return json.dumps(data, sort_keys=True)


def run_seed(base_seed: int, run_id: int) -> int:
    """The seed of run ``run_id`` of a sweep with ``base_seed``: a 32-bit number from numpy's SeedSequence
    of the two (independent streams for neighbouring runs and neighbouring base seeds)."""
    state = np.random.SeedSequence(entropy=int(base_seed), spawn_key=(int(run_id),)).generate_state(1, np.uint32)
    return int(state[0])


def _unravel(index: int, sizes: list[int]) -> list[int]:
    out = []
    for size in reversed(sizes):
        out.append(index % size)
        index //= size
    return out[::-1]


def load_spec(path: str) -> SweepSpec:
    """Reads a spec file (see the module docstring); every mistake is an ExperimentError naming the file."""
    data = input_checks.load_yaml(path, ExperimentError, input_checks.SMALL_FILE)
    stem = os.path.splitext(os.path.basename(path))[0]
    return spec_from_dict(data, os.path.dirname(os.path.abspath(path)), stem, source=path)


def spec_from_dict(data: Any, folder: str = ".", default_name: str = "sweep", source: str = "sweep spec") -> SweepSpec:
    """A spec from a mapping (a spec file's contents); ``folder`` resolves its relative file names."""
    try:
        return _spec(data, os.path.abspath(folder), default_name, source)
    except ExperimentError as e:
        message = str(e)
        raise ExperimentError(message if message.startswith(source) else f"{source}: {message}") from None


def _spec(data: Any, folder: str, default_name: str, source: str) -> SweepSpec:
    E = ExperimentError
    data = input_checks.mapping(data, source, E, _KEYS, required=("job",))
    job = input_checks.string(data["job"], "field 'job'", E, 300)
    kind = job_kind(job, folder)
    name = input_checks.string(data.get("name", default_name), "field 'name'", E, 80)
    description = data.get("description", "")
    if not isinstance(description, str) or len(description) > 2000:
        raise E("field 'description': expected a text of at most 2000 characters")
    robot = _robot_name(input_checks.string(data.get("robot", "seed"), "field 'robot'", E, 300), folder)
    seed = input_checks.integer(data.get("seed", 0), "field 'seed'", E, 0, _MAX_SEED)
    runs = input_checks.integer(data.get("runs", 1), "field 'runs'", E, 1, MAX_RUNS)
    vary = data.get("vary") or {}
    fixed_in = data.get("fixed") or {}
    for where, block in (("vary", vary), ("fixed", fixed_in)):
        if not isinstance(block, dict) or not all(isinstance(k, str) for k in block):
            raise E(f"field '{where}': expected a mapping of parameter names, got {input_checks.short(block)}")
    if kind.parameters is not None:  # an earlier release's flat setting names, warned naming the file
        renamed = []
        for where, block in (("vary", vary), ("fixed", fixed_in)):
            new = {renamed_key(k, source, 4): v for k, v in block.items()}
            if len(new) < len(block):
                twice = next(k for k in block if k in FLAT_KEYS and FLAT_KEYS[k] in block)
                raise E(f"{where}: '{twice}' and '{FLAT_KEYS[twice]}' are one setting, given twice")
            renamed.append(new)
        vary, fixed_in = renamed
    both = sorted(set(vary) & set(fixed_in))
    if both:
        raise E(f"parameter '{both[0]}' is both varied and fixed")
    grid: list[tuple[str, tuple]] = []
    draws: list[tuple[str, Distribution]] = []
    for pname, value in vary.items():
        _check_name(pname, kind, f"vary: '{pname}'")
        if isinstance(value, list):
            grid.append((pname, _axis(pname, value, kind, folder)))
        elif isinstance(value, dict) and len(value) == 1:
            ((form, args),) = value.items()
            if form == "linspace":
                grid.append((pname, _axis(pname, _linspace(pname, args), kind, folder)))
            else:
                draws.append((pname, _distribution(pname, form, args, kind, folder)))
        else:
            raise E(
                f"vary: '{pname}': expected a list (a grid axis) or one of {{{', '.join(DISTRIBUTIONS)}}}: "
                f"[...], got {input_checks.short(value)} (a value the same for every run goes under 'fixed')"
            )
    fixed = []
    for pname, value in fixed_in.items():
        _check_name(pname, kind, f"fixed: '{pname}'")
        fixed.append((pname, _value(pname, value, kind, folder, f"fixed: '{pname}'")))
    if "robot" in dict(draws) or "robot" in fixed_in:
        raise E("vary: 'robot': the robots are a grid axis (a list); one robot goes in the field 'robot'")
    total = math.prod(len(v) for _, v in grid) * runs
    if total > MAX_RUNS:
        raise E(f"the grid times 'runs' makes {total} runs, more than {MAX_RUNS}")
    if draws and runs == 1 and "runs" not in data:
        raise E("drawn parameters need 'runs': how many draws per grid point")
    metrics = _metrics(data.get("metrics"), kind)
    return SweepSpec(
        job=job,
        robot=robot,
        seed=seed,
        runs=runs,
        grid=tuple(grid),
        draws=tuple(draws),
        fixed=tuple(fixed),
        metrics=metrics,
        name=name,
        description=description,
        folder=folder,
    )


def _robot_name(name: str, folder: str) -> str:
    """A preset's name as is; a robot file's name made absolute against the spec's folder."""
    if name in PRESETS:
        return name
    path = name if os.path.isabs(name) else os.path.join(folder, name)
    if not os.path.exists(path):
        raise ExperimentError(
            f"field 'robot': {input_checks.short(name)} is neither a preset ({', '.join(PRESETS)}) nor a file"
            f" (looked for {input_checks.short(path, 120)})"
        )
    return os.path.abspath(path)


def _check_name(pname: str, kind: JobKind, where: str) -> None:
    if pname in RESERVED_COLUMNS:
        raise ExperimentError(f"{where}: '{pname}' is a column of every table; name the parameter otherwise")
    if kind.parameters is None or pname == "robot":
        return
    if pname not in kind.parameters:
        close = difflib.get_close_matches(pname, sorted(kind.parameters), n=1)
        hint = f"did you mean '{close[0]}'?" if close else f"the {kind.name} job takes {', '.join(kind.parameters)}"
        raise ExperimentError(f"{where}: not a parameter of the {kind.name} job ({hint})")


def _value(pname: str, value: Any, kind: JobKind, folder: str, where: str) -> Any:
    """One parameter value checked against its declared type (a callable's: any number, flag or name)."""
    E = ExperimentError
    if pname == "robot":
        return _robot_name(input_checks.string(value, where, E, 300), folder)
    expected = None if kind.parameters is None else kind.parameters[pname]
    if expected is None:
        if isinstance(value, bool | int | float | str):
            if isinstance(value, float) and not math.isfinite(value):
                raise E(f"{where}: expected a finite number, got {value}")
            return value
        raise E(f"{where}: expected a number, true/false or a name, got {input_checks.short(value)}")
    if value == "auto" and pname in _AUTO_SETTINGS:  # the design's value, as in a settings file
        return value
    if expected is bool:
        return input_checks.boolean(value, where, E)
    if expected is int:
        return input_checks.integer(value, where, E, -(2**31), 2**31 - 1)
    if expected is float:
        return input_checks.number(value, where, E)
    if expected == "path":
        text = input_checks.string(value, where, E, 300)
        path = text if os.path.isabs(text) else os.path.join(folder, text)
        if not os.path.exists(path):
            raise E(f"{where}: no such file {input_checks.short(path, 120)}")
        return os.path.abspath(path)
    text = input_checks.string(value, where, E, 300)
    if pname in _CHOICE_SETTINGS:  # a controller, a cable law: refused here with the choices, not in a run
        try:
            with_settings(SimulationConfig(), {pname: text})
        except ConfigError as e:
            raise E(f"{where}: {e}") from None
    return text


_AUTO_SETTINGS = {path for path in setting_paths() if SimulationConfig().get(path) == "auto"}
"""The settings that may say "auto" (the control period, the cable step, the gains, ...): a sweep may fix
one to "auto" too."""

_CHOICE_SETTINGS = {
    path
    for path in setting_paths()
    if isinstance(SimulationConfig().get(path), str) and SimulationConfig().get(path) != "auto"
}
"""The settings that name one of a set (controller, plant.cable_model, nominal_cable_model, ik, integrator)."""


def _axis(pname: str, values: list, kind: JobKind, folder: str) -> tuple:
    where = f"vary: '{pname}'"
    if not values:
        raise ExperimentError(f"{where}: an empty grid axis")
    if len(values) > MAX_RUNS:
        raise ExperimentError(f"{where}: more than {MAX_RUNS} values")
    out = [_value(pname, v, kind, folder, f"{where}[{i}]") for i, v in enumerate(values)]
    return tuple(_same_type(out, where))


def _same_type(values: list, where: str) -> list:
    """One column type per parameter: whole numbers among reals become reals; other mixtures are errors."""
    types = {type(v) for v in values}
    if types <= {int, float} and float in types:
        return [float(v) for v in values]
    if len(types) > 1:
        raise ExperimentError(f"{where}: mixes {' and '.join(sorted(t.__name__ for t in types))} values")
    if len(set(values)) != len(values):
        raise ExperimentError(f"{where}: a value is repeated")
    return values


def _linspace(pname: str, args: Any) -> list:
    where = f"vary: '{pname}': linspace"
    if not isinstance(args, list) or len(args) != 3:
        raise ExperimentError(f"{where}: expected [start, stop, count], got {input_checks.short(args)}")
    start, stop = (input_checks.number(a, where, ExperimentError) for a in args[:2])
    count = input_checks.integer(args[2], f"{where} count", ExperimentError, 1, MAX_RUNS)
    return [float(v) for v in np.linspace(start, stop, count)]


def _distribution(pname: str, form: Any, args: Any, kind: JobKind, folder: str) -> Distribution:
    E = ExperimentError
    where = f"vary: '{pname}'"
    if form not in DISTRIBUTIONS:
        raise E(
            f"{where}: unknown distribution {input_checks.short(form)} (expected one of {', '.join(DISTRIBUTIONS)})"
        )
    where = f"{where}: {form}"
    if not isinstance(args, list):
        raise E(f"{where}: expected a list, {DISTRIBUTIONS[form]}, got {input_checks.short(args)}")
    expected = None if kind.parameters is None else kind.parameters.get(pname)
    if form == "choice":
        if not args:
            raise E(f"{where}: an empty choice")
        values = [_value(pname, v, kind, folder, f"{where}[{i}]") for i, v in enumerate(args)]
        return Distribution("choice", tuple(_same_type(values, where)))
    if len(args) != 2:
        raise E(f"{where}: expected two numbers, {DISTRIBUTIONS[form]}, got {input_checks.short(args)}")
    if form == "integers":
        if expected not in (int, None):
            raise E(f"{where}: the parameter is not a whole number")
        lo, hi = (input_checks.integer(a, where, E, -(2**31), 2**31 - 1) for a in args)
        if lo > hi:
            raise E(f"{where}: low {lo} is above high {hi}")
        return Distribution(form, (lo, hi))
    if expected not in (float, None):
        raise E(f"{where}: the parameter is not a real number (use a list or choice for it)")
    a, b = (input_checks.number(v, where, E) for v in args)
    if form in ("uniform", "loguniform") and a > b:
        raise E(f"{where}: low {a:g} is above high {b:g}")
    if form == "loguniform" and a <= 0:
        raise E(f"{where}: the bounds must be positive")
    if form == "normal" and b < 0:
        raise E(f"{where}: the standard deviation {b:g} is negative")
    return Distribution(form, (a, b))


def _metrics(value: Any, kind: JobKind) -> tuple[str, ...]:
    E = ExperimentError
    if value is None:
        if kind.metrics is None:
            raise E(f"field 'metrics': a {kind.name} job's metrics must be listed (the keys its function returns)")
        return kind.default_metrics
    if not isinstance(value, list) or not value:
        raise E(f"field 'metrics': expected a list of metric names, got {input_checks.short(value)}")
    names = [input_checks.string(v, f"metrics[{i}]", E, 80) for i, v in enumerate(value)]
    if len(set(names)) != len(names):
        raise E("field 'metrics': a metric is listed twice")
    if kind.metrics is not None:
        for m in names:
            if m not in kind.metrics:
                close = difflib.get_close_matches(m, sorted(kind.metrics), n=1)
                hint = f"did you mean '{close[0]}'?" if close else f"it has {', '.join(kind.metrics)}"
                raise E(f"metrics: '{m}' is not a metric of the {kind.name} job ({hint})")
    clash = sorted(set(RESERVED_COLUMNS) & set(names))
    if clash:
        raise E(f"metrics: '{clash[0]}' is a column of every table; name the metric otherwise")
    return tuple(names)


__all__ = ["BUILT_IN", "DISTRIBUTIONS", "Distribution", "Run", "SweepSpec", "load_spec", "run_seed", "spec_from_dict"]
