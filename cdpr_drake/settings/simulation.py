"""Simulation settings: control loop, realism of the plant, integrator and logging.

A frozen dataclass, loaded from YAML by Drake's ``yaml_load_typed``
(:func:`load_config`) and checked against physical ranges; SI units.
The defaults are the "realistic" robot of docs/simulation.md: the controller
uses the nominal model while the plant's cables are 10% stiffer, its spools
have Coulomb friction and its encoders count 4096 per spool turn.
"""

from __future__ import annotations

import dataclasses
import numbers
import os
import re
import typing
from dataclasses import dataclass

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed

from cdpr_drake.cables.laws import NOMINAL_CABLE_MODELS, PLANT_CABLE_LAWS
from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.settings.controllers import controller_variant

CABLE_MODELS = tuple(PLANT_CABLE_LAWS)
"""The plant's cable laws (:data:`cdpr_drake.cables.laws.PLANT_CABLE_LAWS`): the straight elastic cable, and
Irvine's elastic catenary (heavy, sagging cables; with a robot's ``cable_weight`` of 0 it is the straight cable)."""

IK_MODES = ("online", "precomputed")
"""Where the PID's desired spool angles come from: "online", the IK LeafSystem in the loop once a control tick
(the paper's MATLAB Code block; teleoperation and a user's online reference need it), or "precomputed", a
planned trajectory's IK sampled once before the run at every tick into a Drake ``TrajectorySource``
(:func:`cdpr_drake.planning.feedforward.sampled_spool_reference`): the same values at the ticks, no Python
for the reference during the run."""

AUTO = "auto"
"""The value of a setting the station derives from the robot's model (gains, cable step, tolerance)."""

INTEGRATORS = ("semi_explicit_euler",)
"""The integration schemes the station supports. The winches hold the cables' force over each cable step
(explicit coupling, evaluated once per step); with the force held, semi-explicit Euler (velocity first,
then position: symplectic) is stable at the seed robot's omega h of about 1.3, while a Runge-Kutta scheme
(its stages seeing a held force) is not."""


@dataclass(frozen=True)
class SimulationConfig:
    """Settings of one simulation.

    Attributes:
        control_period: the controller's sample period (s); its output is held (ZOH).
        integrator: Drake integration scheme of the platform (see :data:`INTEGRATORS`: only
            semi-explicit Euler, fixed step).
        time_step: the cable step (s): the winches evaluate the cables and step
            the spools every time_step, and the integrator's steps are at most
            this long; control_period must be a whole multiple of it. "auto" (the default):
            half the largest step the robot's fastest cable-spool mode allows
            (:func:`cdpr_drake.control.design.largest_stable_step`), a whole fraction of control_period.
        controller: the cable controller: a registered name (:func:`cdpr_drake.settings.controllers.controller_names`:
            "pid", "computed_torque") or ``package.module:NAME`` naming a user's ControllerVariant.
        kp, ki, kd: spool-angle PID gains (N m/rad, N m/(rad s), N m s/rad): "auto" (the default,
            designed from the robot's linearised loop by :func:`cdpr_drake.control.design.design_pid`),
            one number for every cable, or a list of one per cable.
        ct_frequency_hz, ct_damping: the computed-torque controller's task-space natural frequency
            (Hz; "auto": the largest whose loop keeps its margin,
            :func:`cdpr_drake.control.computed_torque.natural_frequency`, which also sets
            ct_regularization) and damping ratio.
        ct_regularization: the damped-least-squares factor of its Jacobian pseudo-inverses.
        tracking_tolerance: the largest position error (m) a run may have; beyond it the run is a
            violation. "auto" (the default): 1e-3 of the frame's diagonal.
        feedforward: add the planned tension, inertia and friction torques.
        tension_margin: the feed-forward plans tensions within [f_min + margin,
            f_max - margin] (N), leaving room for the loop's tension errors. "auto" (the default):
            enough to keep every planned tension at least 10 % of the platform's weight (0 where f_min
            already is).
        ea_error: the plant's cable stiffness is (1 + ea_error) times the controller's.
        ea_uncertainty: each cable's stiffness is further scaled by (1 + ea_uncertainty z),
            z standard normal drawn once per run by a Drake RandomSource (so
            ``SetRandomContext`` draws a new robot; at least 0.1 times the stiffness); 0: none.
        coulomb_friction: the plant's spools have Coulomb friction.
        encoder_counts: encoder counts per spool turn (0: exact angles). "auto" (the default): the
            smallest power of two, at least 4096, whose length step is at most a tenth of the smallest
            planned cable stretch (a stiff cable at a low tension stretches less than a coarse
            encoder's count, and its tension could not be held).
        encoder_noise: Gaussian noise on every encoder sample (rad RMS), drawn
            by a Drake RandomSource (so ``SetRandomContext`` reseeds it); 0: none.
        velocity_filter_hz: cutoff of the first-order filter on encoder velocity.
        log_period: period of the signal loggers (s).
        estimator_period: period of the forward-kinematics estimator (s).
        visual_fps: frames per second of the Meshcat drawing and recording.
        cable_model: the plant's cable law, one of :data:`CABLE_MODELS`.
        nominal_cable_model: the controller's: "catenary" plans the tensions on the
            catenaries' end tangents and pays out the sag-aware unstretched lengths
            (:mod:`cdpr_drake.cables.sag`), "straight" the straight stretched lengths.
        feedforward_rate_hz: how often the feed-forward samples the plan (Hz).
        ik: "online" (the default) or "precomputed", see :data:`IK_MODES` (the controllers whose variant has
            ``precomputed_ik``: the pid).
        command_timeout_periods: the LCM drivers' command timeout, in control periods (default 20): with
            no new command for that long, the driver simulator (and, as documented, a real driver) stops
            using the last torque and holds the static tensions at the last measured pose.
    """

    control_period: float = 1e-3
    integrator: str = "semi_explicit_euler"
    time_step: float | int | str = AUTO
    controller: str = "pid"
    kp: list[float] | float | int | str = AUTO
    ki: list[float] | float | int | str = AUTO
    kd: list[float] | float | int | str = AUTO
    ct_frequency_hz: float | int | str = AUTO
    ct_damping: float = 1.0
    ct_regularization: float = 0.005
    tracking_tolerance: float | int | str = AUTO
    feedforward: bool = True
    tension_margin: float | int | str = AUTO
    ea_error: float = 0.10
    ea_uncertainty: float = 0.0
    coulomb_friction: bool = True
    encoder_counts: int | str = AUTO
    encoder_noise: float = 0.0
    velocity_filter_hz: float = 400.0
    log_period: float = 2e-3
    estimator_period: float = 1e-2
    visual_fps: float = 30.0
    cable_model: str = "straight"
    nominal_cable_model: str = "straight"
    feedforward_rate_hz: float = 200.0
    ik: str = "online"
    command_timeout_periods: int = 20

    def __post_init__(self) -> None:
        for name, (lo, hi, unit) in _RANGES.items():
            value = input_checks.number(
                getattr(self, name), f"field '{name}'", ConfigError, lo, hi, unit, lo_open=name in _POSITIVE
            )
            object.__setattr__(self, name, value)
        input_checks.choice(self.integrator, "field 'integrator'", ConfigError, INTEGRATORS)
        input_checks.choice(self.cable_model, "field 'cable_model'", ConfigError, CABLE_MODELS)
        input_checks.choice(self.nominal_cable_model, "field 'nominal_cable_model'", ConfigError, NOMINAL_CABLE_MODELS)
        input_checks.choice(self.ik, "field 'ik'", ConfigError, IK_MODES)
        for name in ("feedforward", "coulomb_friction"):
            input_checks.boolean(getattr(self, name), f"field '{name}'", ConfigError)
        input_checks.integer(self.command_timeout_periods, "field 'command_timeout_periods'", ConfigError, 1, 10**6)
        if self.encoder_counts != AUTO:
            input_checks.integer(self.encoder_counts, "field 'encoder_counts'", ConfigError, 0, 2**32)
        controller_variant(self.controller)  # a registered name, or a user's variant imported and registered
        for name, (lo, hi, unit) in _AUTO_RANGES.items():
            object.__setattr__(self, name, _auto_or_number(getattr(self, name), name, lo, hi, unit))
        for name, (lo, hi, unit) in _GAIN_RANGES.items():
            object.__setattr__(self, name, _gain(getattr(self, name), name, lo, hi, unit))
        if self.time_step != AUTO:
            ratio = self.control_period / self.number("time_step")
            if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
                raise ConfigError(
                    f"field 'time_step': the control period {self.control_period:g} s is not a whole multiple of "
                    f"the cable step {self.number('time_step'):g} s"
                )

    def number(self, name: str) -> float:
        """The numeric setting ``name``, resolved (:func:`cdpr_drake.settings.resolution.resolve_loop` replaces
        "auto")."""
        value = getattr(self, name)
        if isinstance(value, str) or np.ndim(value) != 0:
            raise ConfigError(f"field '{name}': {input_checks.short(value)} is not resolved to one number")
        return float(value)

    def drawing_period(self) -> float:
        """The drawing's period (s): 1 / visual_fps rounded to a whole number of cable steps (at least one),
        so that a frame never falls between two steps (:meth:`check_event_periods`). Needs the step resolved."""
        h = self.number("time_step")
        return h * max(1, round(1.0 / (self.visual_fps * h)))

    def check_event_periods(self) -> None:
        """Refuses a log or estimator period that is not a whole multiple of the resolved cable step.

        An event between two cable steps splits the plant's integration step while the cables' force stays
        held from the step's start, which feeds energy into the stiff cable modes (docs/simulation.md): on
        the seed's default move a log period of 0.1 ms against the 1 ms step gave 0.18 m of error, and a
        NaN force with drawing. The drawing's period is rounded instead (:meth:`drawing_period`).
        """
        h = self.number("time_step")
        for name in ("log_period", "estimator_period"):
            period = float(getattr(self, name))
            ratio = period / h
            if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0):
                k = max(1, round(ratio))
                raise ConfigError(
                    f"field '{name}': {period:g} s is not a whole multiple of the cable step {h:.6g} s (an event "
                    f"between cable steps splits the plant's step and feeds energy into the cables); use "
                    f"{k * h:.6g} s or another multiple"
                )

    def per_cable(self, name: str) -> list[float]:
        """The gains ``name`` as a list, resolved (one per cable after
        :func:`cdpr_drake.settings.resolution.resolve_loop`)."""
        value = getattr(self, name)
        if isinstance(value, str):
            raise ConfigError(f"field '{name}': \"auto\" is not resolved")
        return [float(v) for v in np.atleast_1d(np.asarray(value, float))]

    @property
    def gains_auto(self) -> bool:
        """True if any PID gain is designed from the model ("auto")."""
        return AUTO in (self.kp, self.ki, self.kd)

    def replace(self, **changes) -> SimulationConfig:
        return dataclasses.replace(self, **changes)

    @staticmethod
    def ideal() -> SimulationConfig:
        """The exact model: no friction, no stiffness error, exact encoders."""
        return SimulationConfig(ea_error=0.0, coulomb_friction=False, encoder_counts=0)


_RANGES: dict[str, tuple[float, float, str]] = {
    "control_period": (1e-5, 1.0, "s"),  # 100 kHz at most: a servo drive's loop, not a typo's 1e-9
    "ct_damping": (0.05, 10.0, ""),
    "ct_regularization": (0.0, 10.0, ""),
    "ea_error": (-0.9, 10.0, ""),
    "ea_uncertainty": (0.0, 1.0, ""),
    "encoder_noise": (0.0, 1.0, "rad"),
    "velocity_filter_hz": (0.0, 1e6, "Hz"),
    "log_period": (0.0, 10.0, "s"),
    "estimator_period": (0.0, 10.0, "s"),
    "visual_fps": (0.0, 1000.0, "Hz"),
    "feedforward_rate_hz": (0.0, 1e4, "Hz"),
}
"""The range [lo, hi] and unit of each numeric setting (beyond it a value is a typo)."""
_AUTO_RANGES: dict[str, tuple[float, float, str]] = {
    "time_step": (1e-6, 1.0, "s"),
    "ct_frequency_hz": (0.0, 1e4, "Hz"),
    "tracking_tolerance": (0.0, 1e6, "m"),
    "tension_margin": (0.0, 1e6, "N"),
}
"""Settings that are "auto" or a positive number in (lo, hi]."""
_GAIN_RANGES: dict[str, tuple[float, float, str]] = {
    "kp": (0.0, 1e9, "N m/rad"),
    "ki": (0.0, 1e10, "N m/(rad s)"),
    "kd": (0.0, 1e7, "N m s/rad"),
}
"""The PID gains: "auto", one number, or one per cable, each in [lo, hi]."""


def numeric_ranges() -> dict[str, tuple[float, float, bool]]:
    """Every numeric setting's (lo, hi, lo_open): a value v is in range when lo <= v <= hi (lo < v when
    lo_open). "auto" settings and the gains are numbers in their ranges too, when given as numbers."""
    ranges = {name: (lo, hi, name in _POSITIVE) for name, (lo, hi, _) in _RANGES.items()}
    ranges.update({name: (lo, hi, name != "tension_margin") for name, (lo, hi, _) in _AUTO_RANGES.items()})
    return ranges


def _auto_or_number(value, name: str, lo: float, hi: float, unit: str):
    if isinstance(value, str):
        if value != AUTO:
            raise ConfigError(f"field '{name}': expected a number or \"auto\", got {input_checks.short(value)}")
        return value
    return input_checks.number(value, f"field '{name}'", ConfigError, lo, hi, unit, lo_open=name != "tension_margin")


def _gain(value, name: str, lo: float, hi: float, unit: str):
    if isinstance(value, str):
        return _auto_or_number(value, name, lo, hi, unit)
    if isinstance(value, bool) or not isinstance(value, numbers.Real | list | tuple | np.ndarray):
        got = input_checks.short(value)
        raise ConfigError(f"field '{name}': expected a number, a list of numbers or \"auto\", got {got}")
    if isinstance(value, list | tuple | np.ndarray):
        array = input_checks.array(value, f"field '{name}'", ConfigError, (None,), lo, hi, unit)
        if array.size == 0:
            raise ConfigError(f"field '{name}': expected one gain per cable, got an empty list")
        return tuple(float(v) for v in array)
    return input_checks.number(value, f"field '{name}'", ConfigError, lo, hi, unit)


_POSITIVE = {
    "velocity_filter_hz",
    "log_period",
    "estimator_period",
    "visual_fps",
    "feedforward_rate_hz",
}


def typed_text(data: object) -> str:
    """``data`` (as the strict loader read it) written back as YAML that PyYAML's 1.1 resolver, under Drake's
    ``yaml_load_typed``, reads to the same values: a string such as '1:30' or '010' is quoted, a float is
    written with its point. The two parses of a settings file cannot disagree."""
    return yaml.safe_dump(data, default_flow_style=True, width=2**16)


def config_from_dict(data: dict, source: str = "config") -> SimulationConfig:
    """A config from a mapping; unknown keys and wrong types are errors naming ``source``."""
    known = {f.name for f in dataclasses.fields(SimulationConfig)}
    input_checks.mapping(data, source, ConfigError, known)
    try:
        return SimulationConfig(**data)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None


def settings_schema(frozen: type) -> type:
    """A mutable dataclass with the fields, resolved types and defaults of ``frozen``, as yaml_load_typed fills."""
    hints = typing.get_type_hints(frozen)
    fields = [(f.name, hints[f.name], dataclasses.field(default=f.default)) for f in dataclasses.fields(frozen)]
    return dataclasses.make_dataclass(f"{frozen.__name__}File", fields)


_SCHEMA = settings_schema(SimulationConfig)
_TYPE_NAMES = {"float": "a number", "int": "a whole number", "bool": "true or false", "str": "a name"}


def _plain(message: str) -> str:
    """yaml_load_typed's type error in the words of the other loaders: "field 'kp': expected a number, got True"."""
    union = re.match(
        r"The schema sum type for '(\w+)' cannot accept a yaml value '(.*)' of type .* only one of \((.*)\) are",
        message,
        re.S,
    )
    if union:
        name, got, kinds = union.groups()
        wanted = (
            "a number, a list of numbers" if "list" in kinds else "a number" if "float" in kinds else "a whole number"
        )
        return f"field '{name}': expected {wanted} or \"auto\", got {got[:60]}"
    m = re.match(r"Expected a <class '(\w+)'> value for '(\w+)' but instead got (.*)", message, re.S)
    if not m:
        return input_checks.short(message, 200)
    kind, name, got = m.groups()
    value = re.search(r"\((.*)\)$", got)
    shown = value.group(1) if value else got.replace("non-scalar yaml data of type", "a").replace("<class '", "")
    shown = shown.strip("'>")[:60]
    return f"field '{name}': expected {_TYPE_NAMES.get(kind, kind)}, got {shown}"


PRESET_SETTINGS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "settings")
"""Settings files shipped for presets whose station differs from the defaults (``building.yaml``)."""


BUILD_TENSION_MARGIN = 1.0
"""A build's feed-forward plans tensions >= f_min + 1 N when no settings say otherwise (docs/construction.md)."""


def default_settings(robot: object, *, build: bool = False) -> SimulationConfig:
    """The settings a run uses when none are given: the one default path of build_diagram, simulate_build,
    the jobs, the sweeps and the command line.

    ``robot``: a CableRobot or its name. The settings shipped for a preset of that name
    (``data/settings/NAME.yaml``: ``building``, ``seed_crossed``), else the defaults; for a build
    (``build``) without shipped settings, the defaults with :data:`BUILD_TENSION_MARGIN`. Only a plain
    name (letters, digits, underscores) is looked up: a robot file's name is the user's, not a path.
    """
    name = str(getattr(robot, "name", robot))
    path = os.path.join(PRESET_SETTINGS_DIR, f"{name}.yaml")
    if re.fullmatch(r"[A-Za-z0-9_]{1,80}", name) and os.path.exists(path):
        return load_config(path)
    return SimulationConfig(tension_margin=BUILD_TENSION_MARGIN) if build else SimulationConfig()


def load_config(path: str) -> SimulationConfig:
    """Reads a settings YAML file; an empty one gives the defaults.

    The file is read and parsed by the strict loader of :mod:`cdpr_drake.common.input_checks`
    (size cap, UTF-8, unique keys, bounded nesting), its keys checked (an
    unknown one is named, with the nearest setting), then loaded by Drake's
    ``yaml_load_typed`` into the settings' dataclass and checked against the
    physical ranges.
    """
    max_bytes, max_nodes = input_checks.SETTINGS_FILE
    text = input_checks.read_text(path, ConfigError, max_bytes)
    data = input_checks.parse_yaml(text, path, ConfigError, max_nodes)
    if data is None:
        return SimulationConfig()
    input_checks.mapping(data, path, ConfigError, {f.name for f in dataclasses.fields(SimulationConfig)})
    config_from_dict(data, path)  # types and ranges on the values as read: "false" is text, 010 is ten
    try:
        loaded = yaml_load_typed(schema=_SCHEMA, data=typed_text(data))
    except OverflowError:  # a huge whole number: the strict check names the field and its range
        config_from_dict(data, path)
        raise ConfigError(f"{path}: a number is beyond the range of a float") from None
    except (RuntimeError, ValueError, TypeError) as e:
        raise ConfigError(f"{path}: {_plain(str(e))}") from None
    return config_from_dict(dataclasses.asdict(loaded), path)
