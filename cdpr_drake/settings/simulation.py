"""Simulation settings: the control loop's, and by concern the plant's realism, the encoders, each
controller's and the logging's (:data:`GROUPS`).

Frozen dataclasses, loaded from YAML by Drake's ``yaml_load_typed``
(:func:`load_config`) and checked against physical ranges; SI units. A user's
:class:`SimulationConfig` may say "auto"; a run's :class:`ResolvedConfig` cannot.
The defaults are the "realistic" robot of docs/simulation.md: the controller
uses the nominal model while the plant's cables are 10% stiffer, its spools
have Coulomb friction and its encoders count 4096 per spool turn.
"""

from __future__ import annotations

import dataclasses
import difflib
import numbers
import os
import re
import typing
import warnings
from dataclasses import dataclass

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed

from cdpr_drake.cables.laws import NOMINAL_CABLE_MODELS, PLANT_CABLE_LAWS
from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import ConfigError, SettingsRenamedWarning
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

AUTO_CONTROL_PERIODS = (1e-3, 5e-4, 2.5e-4, 2e-4, 1.25e-4, 1e-4)
"""The control periods (s) ``control_period: auto`` tries, slowest first: 1, 2, 4, 5, 8 and 10 kHz (servo
drives close their loops at several kHz; a robot that needs more than 10 kHz is refused with that figure)."""

INTEGRATORS = ("semi_explicit_euler",)
"""The integration schemes the station supports. The winches hold the cables' force over each cable step
(explicit coupling, evaluated once per step); with the force held, semi-explicit Euler (velocity first,
then position: symplectic) is stable at the seed robot's omega h of about 1.3, while a Runge-Kutta scheme
(its stages seeing a held force) is not."""


GROUP_RANGES: dict[str, tuple[float, float, str, bool]] = {
    "plant.ea_error": (-0.9, 10.0, "", False),
    "plant.ea_uncertainty": (0.0, 1.0, "", False),
    "encoders.noise": (0.0, 1.0, "rad", False),
    "encoders.velocity_filter_hz": (0.0, 1e6, "Hz", True),
    "computed_torque.damping": (0.05, 10.0, "", False),
    "computed_torque.regularization": (0.0, 10.0, "", False),
    "logging.log_period": (0.0, 10.0, "s", True),
    "logging.visual_fps": (0.0, 1000.0, "Hz", True),
}
"""Each numeric group setting's range [lo, hi], unit and whether lo itself is excluded (beyond it a value
is a typo): the groups' checks and :func:`numeric_ranges` read it."""
CT_FREQUENCY_RANGE = (0.0, 1e4, "Hz")
"""``computed_torque.frequency_hz``, when a number ("auto" otherwise): (0, 1e4] Hz."""


def _check_ranges(group: object, prefix: str) -> None:
    """Each numeric field of ``group`` (a frozen settings dataclass) in its :data:`GROUP_RANGES` range."""
    for path, (lo, hi, unit, lo_open) in GROUP_RANGES.items():
        if not path.startswith(prefix):
            continue
        name = path[len(prefix) :]
        value = input_checks.number(getattr(group, name), f"field '{path}'", ConfigError, lo, hi, unit, lo_open=lo_open)
        object.__setattr__(group, name, value)


@dataclass(frozen=True)
class PlantRealism:
    """How the simulated plant differs from the controller's nominal model.

    Attributes:
        cable_model: the plant's cable law, one of :data:`CABLE_MODELS`.
        ea_error: the plant's cable stiffness is (1 + ea_error) times the controller's.
        ea_uncertainty: each cable's stiffness is further scaled by (1 + ea_uncertainty z), z standard normal
            drawn once per run by a Drake RandomSource (so ``SetRandomContext`` draws a new robot; at least
            0.1 times the stiffness); 0: none.
        coulomb_friction: the plant's spools have Coulomb friction.
    """

    cable_model: str = "straight"
    ea_error: float = 0.10
    ea_uncertainty: float = 0.0
    coulomb_friction: bool = True

    def __post_init__(self) -> None:
        _check_ranges(self, "plant.")
        input_checks.choice(self.cable_model, "field 'plant.cable_model'", ConfigError, CABLE_MODELS)
        input_checks.boolean(self.coulomb_friction, "field 'plant.coulomb_friction'", ConfigError)

    def replace(self, **changes) -> PlantRealism:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class Encoders:
    """The spool encoders and the filter on their speed.

    Attributes:
        counts: encoder counts per spool turn (0: exact angles). "auto" (the default): the smallest power
            of two, at least 4096, whose length step is at most a tenth of the smallest planned cable stretch
            (a stiff cable at a low tension stretches less than a coarse encoder's count, and its tension
            could not be held).
        noise: Gaussian noise on every encoder sample (rad RMS), drawn by a Drake RandomSource (so
            ``SetRandomContext`` reseeds it); 0: none.
        velocity_filter_hz: cutoff of the first-order filter on encoder velocity (Hz).
    """

    counts: int | str = AUTO
    noise: float = 0.0
    velocity_filter_hz: float = 400.0

    def __post_init__(self) -> None:
        _check_ranges(self, "encoders.")
        if self.counts != AUTO:
            input_checks.integer(self.counts, "field 'encoders.counts'", ConfigError, 0, 2**32)

    def replace(self, **changes) -> Encoders:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class PidSettings:
    """The spool-angle PID's gains (the ``pid`` controller; the computed-torque controller's inner PD takes kp
    and kd). Each is "auto" (the default: designed from the robot's linearised loop by
    :func:`cdpr_drake.control.design.design_pid`), one number for every cable, or a list of one per cable.

    Attributes:
        kp: N m/rad.
        ki: N m/(rad s).
        kd: N m s/rad.
    """

    kp: list[float] | float | int | str = AUTO
    ki: list[float] | float | int | str = AUTO
    kd: list[float] | float | int | str = AUTO

    def __post_init__(self) -> None:
        for name, (lo, hi, unit) in _GAIN_RANGES.items():
            object.__setattr__(self, name, _gain(getattr(self, name), f"pid.{name}", lo, hi, unit))

    def replace(self, **changes) -> PidSettings:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class ComputedTorqueSettings:
    """The computed-torque controller's task-space loop (the ``computed_torque`` controller).

    Attributes:
        frequency_hz: its natural frequency (Hz). "auto" (the default): the largest whose loop keeps its
            margin (:func:`cdpr_drake.control.computed_torque.natural_frequency`, which also sets
            ``regularization``).
        damping: its damping ratio.
        regularization: the damped-least-squares factor of its Jacobian pseudo-inverses.
    """

    frequency_hz: float | int | str = AUTO
    damping: float = 1.0
    regularization: float = 0.005

    def __post_init__(self) -> None:
        _check_ranges(self, "computed_torque.")
        value = _auto_or_number(self.frequency_hz, "computed_torque.frequency_hz", *CT_FREQUENCY_RANGE)
        object.__setattr__(self, "frequency_hz", value)

    def replace(self, **changes) -> ComputedTorqueSettings:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class LoggingSettings:
    """What a run records.

    Attributes:
        log_period: period of the signal loggers (s); a whole multiple of the cable step.
        visual_fps: frames per second of the Meshcat drawing and recording.
    """

    log_period: float = 2e-3
    visual_fps: float = 30.0

    def __post_init__(self) -> None:
        _check_ranges(self, "logging.")

    def replace(self, **changes) -> LoggingSettings:
        return dataclasses.replace(self, **changes)


GROUPS: dict[str, type] = {
    "plant": PlantRealism,
    "encoders": Encoders,
    "pid": PidSettings,
    "computed_torque": ComputedTorqueSettings,
    "logging": LoggingSettings,
}
"""The settings' groups by concern: the field of :class:`SimulationConfig` and its dataclass."""

FLAT_KEYS: dict[str, str] = {
    "cable_model": "plant.cable_model",
    "ea_error": "plant.ea_error",
    "ea_uncertainty": "plant.ea_uncertainty",
    "coulomb_friction": "plant.coulomb_friction",
    "encoder_counts": "encoders.counts",
    "encoder_noise": "encoders.noise",
    "velocity_filter_hz": "encoders.velocity_filter_hz",
    "kp": "pid.kp",
    "ki": "pid.ki",
    "kd": "pid.kd",
    "ct_frequency_hz": "computed_torque.frequency_hz",
    "ct_damping": "computed_torque.damping",
    "ct_regularization": "computed_torque.regularization",
    "log_period": "logging.log_period",
    "visual_fps": "logging.visual_fps",
}
"""An earlier release's flat settings and where each is now: a settings file, a sweep's axis, a scenario and
``SimulationConfig(...)`` still take the old key for one release, with a :class:`SettingsRenamedWarning`."""


def renamed_key(key: str, source: str, stacklevel: int = 3) -> str:
    """The setting ``key`` names: itself, or (with a warning naming ``source``) the new path of a flat key."""
    if key not in FLAT_KEYS:
        return key
    warnings.warn(
        f"{source}: setting '{key}' is now '{FLAT_KEYS[key]}' (the settings are grouped by concern); the old key "
        "goes in the next release",
        SettingsRenamedWarning,
        stacklevel=stacklevel,
    )
    return FLAT_KEYS[key]


def nested(values: dict, source: str) -> dict:
    """``values`` (a settings mapping, as a file or a caller gives it) with flat old keys moved into their
    groups (warned once each, naming ``source``) and dotted paths ("plant.ea_error") opened into groups,
    in any order; the caller's mappings are not changed. A group given as a mapping and by paths is merged
    (the same setting given twice is refused); a group given as its dataclass takes the paths over it."""
    out: dict = {}
    paths: dict[str, dict] = {}  # group -> {field: value} from dotted and old flat keys
    given_as: dict[tuple[str, str], str] = {}
    for key, value in values.items():
        path = renamed_key(key, source, stacklevel=4) if isinstance(key, str) else key
        if isinstance(path, str) and "." in path and path.split(".", 1)[0] in GROUPS:
            group, name = path.split(".", 1)
            if name in paths.setdefault(group, {}):
                raise ConfigError(f"{source}: field '{path}': given twice (as '{given_as[group, name]}' and '{key}')")
            paths[group][name] = value
            given_as[group, name] = key
        else:
            out[path] = dict(value) if path in GROUPS and isinstance(value, dict) else value
    for group, changes in paths.items():
        base = out.get(group)
        if base is None and group not in out:
            out[group] = dict(changes)
        elif isinstance(base, dict):
            twice = sorted(set(base) & set(changes))
            if twice:
                key = given_as[group, twice[0]]
                raise ConfigError(f"{source}: field '{group}.{twice[0]}': given twice (as '{key}' and in '{group}')")
            out[group] = {**base, **changes}
        elif isinstance(base, GROUPS[group]):
            out[group] = {**vars(base), **changes}
        else:
            raise ConfigError(f"{source}: field '{group}': expected a mapping, got {input_checks.short(base)}")
    return out


@dataclass(frozen=True)
class SimulationConfig:
    """Settings of one simulation, as a user gives them: the loop's own settings at the top, the rest grouped
    by concern (:data:`GROUPS`). A setting the station derives from the robot's model may say "auto";
    :class:`ResolvedConfig` is the same settings with every "auto" replaced by its number.

    Attributes:
        control_period: the controller's sample period (s); its output is held (ZOH). "auto" (the default):
            designed with the gains, the slowest of :data:`AUTO_CONTROL_PERIODS` (1 to 10 kHz) whose loop
            meets the damping and margin targets at every checked pose, else the slowest stable with the
            margin (:func:`cdpr_drake.settings.resolution.resolve_loop`); a number is checked as given.
        integrator: Drake integration scheme of the platform (see :data:`INTEGRATORS`: only
            semi-explicit Euler, fixed step).
        time_step: the cable step (s): the winches evaluate the cables and step
            the spools every time_step, and the integrator's steps are at most
            this long; control_period must be a whole multiple of it. "auto" (the default):
            half the largest step the robot's fastest cable-spool mode allows
            (:func:`cdpr_drake.control.design.largest_stable_step`), a whole fraction of control_period.
        controller: the cable controller: a registered name (:func:`cdpr_drake.settings.controllers.controller_names`:
            "pid", "computed_torque") or ``package.module:NAME`` naming a user's ControllerVariant.
        tracking_tolerance: the largest position error (m) a run may have; beyond it the run is a
            violation. "auto" (the default): 1e-3 of the frame's diagonal.
        feedforward: add the planned tension, inertia and friction torques.
        tension_margin: the feed-forward plans tensions within [f_min + margin,
            f_max - margin] (N), leaving room for the loop's tension errors. "auto" (the default):
            enough to keep every planned tension at least 10 % of the platform's weight (0 where f_min
            already is).
        nominal_cable_model: the controller's cable law: "catenary" plans the tensions on the
            catenaries' end tangents and pays out the sag-aware unstretched lengths
            (:mod:`cdpr_drake.cables.sag`), "straight" the straight stretched lengths.
        feedforward_rate_hz: how often the feed-forward samples the plan (Hz).
        ik: "online" (the default) or "precomputed", see :data:`IK_MODES` (the controllers whose variant has
            ``precomputed_ik``: the pid).
        estimator_period: period of the forward-kinematics estimator (s).
        command_timeout_periods: the LCM drivers' command timeout, in control periods (default 20): with
            no new command for that long, the driver simulator (and, as documented, a real driver) stops
            using the last torque and holds the static tensions at the last measured pose.
        plant: the plant's realism (:class:`PlantRealism`: cable law, stiffness error, friction).
        encoders: the encoders (:class:`Encoders`: counts, noise, speed filter).
        pid: the PID's gains (:class:`PidSettings`).
        computed_torque: the computed-torque controller's settings (:class:`ComputedTorqueSettings`).
        logging: the loggers and the drawing (:class:`LoggingSettings`).

    An earlier release's flat keywords (``SimulationConfig(ea_error=0.2)``, :data:`FLAT_KEYS`) still work,
    with a :class:`SettingsRenamedWarning`; so does reading them (``config.ea_error``).
    """

    control_period: float | int | str = AUTO
    integrator: str = "semi_explicit_euler"
    time_step: float | int | str = AUTO
    controller: str = "pid"
    tracking_tolerance: float | int | str = AUTO
    feedforward: bool = True
    tension_margin: float | int | str = AUTO
    nominal_cable_model: str = "straight"
    feedforward_rate_hz: float = 200.0
    ik: str = "online"
    estimator_period: float = 1e-2
    command_timeout_periods: int = 20
    plant: PlantRealism = dataclasses.field(default_factory=PlantRealism)
    encoders: Encoders = dataclasses.field(default_factory=Encoders)
    pid: PidSettings = dataclasses.field(default_factory=PidSettings)
    computed_torque: ComputedTorqueSettings = dataclasses.field(default_factory=ComputedTorqueSettings)
    logging: LoggingSettings = dataclasses.field(default_factory=LoggingSettings)

    def __post_init__(self) -> None:
        for name, (lo, hi, unit) in _RANGES.items():
            value = input_checks.number(
                getattr(self, name), f"field '{name}'", ConfigError, lo, hi, unit, lo_open=name in _POSITIVE
            )
            object.__setattr__(self, name, value)
        for name, kind in GROUPS.items():
            group = getattr(self, name)
            if group is None and name in self._UNUSED_GROUPS:
                continue
            if isinstance(group, dict):  # a mapping for a group, as a caller may write it
                group = _group_from_dict(kind, group, name, "settings")
                object.__setattr__(self, name, group)
            elif not isinstance(group, kind):
                raise ConfigError(f"field '{name}': expected a {kind.__name__}, got {input_checks.short(group)}")
        input_checks.choice(self.integrator, "field 'integrator'", ConfigError, INTEGRATORS)
        input_checks.choice(self.nominal_cable_model, "field 'nominal_cable_model'", ConfigError, NOMINAL_CABLE_MODELS)
        input_checks.choice(self.ik, "field 'ik'", ConfigError, IK_MODES)
        input_checks.boolean(self.feedforward, "field 'feedforward'", ConfigError)
        input_checks.integer(self.command_timeout_periods, "field 'command_timeout_periods'", ConfigError, 1, 10**6)
        controller_variant(self.controller)  # a registered name, or a user's variant imported and registered
        for name, (lo, hi, unit) in _AUTO_RANGES.items():
            object.__setattr__(self, name, _auto_or_number(getattr(self, name), name, lo, hi, unit))
        if AUTO not in (self.time_step, self.control_period):
            ratio = self.number("control_period") / self.number("time_step")
            if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
                raise ConfigError(
                    f"field 'time_step': the control period {self.number('control_period'):g} s is not a whole "
                    f"multiple of the cable step {self.number('time_step'):g} s"
                )

    _UNUSED_GROUPS: typing.ClassVar[tuple[str, ...]] = ()
    """Groups that may be None: none here (a resolved config drops the groups of the controllers not run)."""

    def __getattr__(self, name: str):
        # Only reached for a name that is no field: an earlier release's flat setting reads its new place.
        if name in FLAT_KEYS:
            return self.get(renamed_key(name, "SimulationConfig"))
        raise AttributeError(f"{type(self).__name__!r} has no attribute {name!r}")

    def get(self, path: str):
        """The setting at ``path``: a field ("control_period") or a group's ("plant.ea_error"); an earlier
        release's flat name is warned and read at its new place."""
        path = renamed_key(path, "SimulationConfig", stacklevel=4)
        value: object = self
        for part in path.split("."):
            if value is None:  # a resolved config's group of a controller the run does not use
                raise ConfigError(
                    f"setting '{path}': this run's {self.controller} controller resolved no {path.split('.')[0]} "
                    "settings (a resolved config holds only the groups its controller's fields name)"
                )
            if not dataclasses.is_dataclass(value) or part not in {f.name for f in dataclasses.fields(value)}:
                close = difflib.get_close_matches(path, setting_paths(), n=1)
                hint = f"did you mean '{close[0]}'?" if close else f"settings: {', '.join(setting_paths())}"
                raise ConfigError(f"setting '{path}': unknown ({hint})")
            value = object.__getattribute__(value, part)
        return value

    def number(self, path: str) -> float:
        """The numeric setting at ``path``, resolved (:func:`cdpr_drake.settings.resolution.resolve_loop`
        replaces "auto")."""
        value = self.get(path)
        if isinstance(value, str) or np.ndim(value) != 0:
            raise ConfigError(f"field '{path}': {input_checks.short(value)} is not resolved to one number")
        return float(value)

    def longest_period(self) -> float:
        """The longest control period (s) the run may have: the setting, or the slowest that "auto" tries
        (what a cost estimate before the design takes: at least one control tick per period)."""
        return AUTO_CONTROL_PERIODS[0] if self.control_period == AUTO else self.number("control_period")

    def drawing_period(self) -> float:
        """The drawing's period (s): 1 / visual_fps rounded to a whole number of cable steps (at least one),
        so that a frame never falls between two steps (:meth:`check_event_periods`). Needs the step resolved."""
        h = self.number("time_step")
        return h * max(1, round(1.0 / (self.logging.visual_fps * h)))

    def check_event_periods(self) -> None:
        """Refuses a log or estimator period that is not a whole multiple of the resolved cable step.

        An event between two cable steps splits the plant's integration step while the cables' force stays
        held from the step's start, which feeds energy into the stiff cable modes (docs/simulation.md): on
        the seed's default move a log period of 0.1 ms against the 1 ms step gave 0.18 m of error, and a
        NaN force with drawing. The drawing's period is rounded instead (:meth:`drawing_period`).
        """
        h = self.number("time_step")
        for path in ("logging.log_period", "estimator_period"):
            period = float(self.get(path))
            ratio = period / h
            if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0):
                k = max(1, round(ratio))
                raise ConfigError(
                    f"field '{path}': {period:g} s is not a whole multiple of the cable step {h:.6g} s (an event "
                    f"between cable steps splits the plant's step and feeds energy into the cables); use "
                    f"{k * h:.6g} s or another multiple"
                )

    def per_cable(self, path: str) -> list[float]:
        """The gains at ``path`` ("pid.kp") as a list, resolved (one per cable after
        :func:`cdpr_drake.settings.resolution.resolve_loop`)."""
        value = self.get(path)
        if isinstance(value, str):
            raise ConfigError(f"field '{path}': \"auto\" is not resolved")
        return [float(v) for v in np.atleast_1d(np.asarray(value, float))]

    @property
    def gains_auto(self) -> bool:
        """True if any PID gain is designed from the model ("auto")."""
        return AUTO in (self.pid.kp, self.pid.ki, self.pid.kd)

    def replace(self, **changes) -> SimulationConfig:
        """A copy with ``changes``: fields, groups (``plant=PlantRealism(...)``), or an earlier release's flat
        keys (warned)."""
        return with_settings(self, changes, "SimulationConfig.replace", stacklevel=4)

    def as_dict(self) -> dict:
        """The settings as a nested mapping of plain values (tuples as lists), as a settings file holds them."""
        return _plain_values(dataclasses.asdict(self))

    @staticmethod
    def ideal() -> SimulationConfig:
        """The exact model: no friction, no stiffness error, exact encoders."""
        return SimulationConfig(plant=PlantRealism(ea_error=0.0, coulomb_friction=False), encoders=Encoders(counts=0))


_dataclass_init = SimulationConfig.__init__


def _init(self, *args, **changes) -> None:
    changes = nested(changes, "SimulationConfig") if any(k in FLAT_KEYS or "." in k for k in changes) else changes
    unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(SimulationConfig)})
    if unknown:
        close = difflib.get_close_matches(unknown[0], setting_paths(), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError(f"SimulationConfig: setting '{unknown[0]}': unknown{hint}")
    _dataclass_init(self, *args, **changes)


SimulationConfig.__init__ = _init  # type: ignore[method-assign]  # flat keywords of an earlier release, warned


CONTROLLER_GROUPS = ("pid", "computed_torque")
"""The groups that belong to controllers: a run reads those its controller's fields name."""


class ResolvedConfig(SimulationConfig):
    """The settings of one run with every "auto" resolved to its number
    (:func:`cdpr_drake.settings.resolution.resolve_loop` makes it; the gains are one tuple per cable).

    It cannot say "auto": constructing one (or ``replace`` on one) with "auto" anywhere raises ConfigError.
    The groups of the controllers the run does not use (:data:`CONTROLLER_GROUPS` its controller's
    fields do not name: ``computed_torque`` in a PID run) are None, so that nothing reads settings the run
    did not resolve.
    """

    _UNUSED_GROUPS = CONTROLLER_GROUPS

    def __post_init__(self) -> None:
        super().__post_init__()
        left = [
            path
            for path in setting_paths()
            if getattr(self, path.split(".")[0]) is not None
            and isinstance(self.get(path), str)
            and self.get(path) == AUTO
        ]
        if left:
            raise ConfigError(f'a resolved config cannot say "auto" ({", ".join(left)})')
        needed = {path.split(".")[0] for path in controller_variant(self.controller).fields}
        missing = [name for name in CONTROLLER_GROUPS if name in needed and getattr(self, name) is None]
        if missing:
            raise ConfigError(
                f"a resolved config of the {self.controller} controller needs its settings {', '.join(missing)}: "
                "resolve the user's settings again (cdpr_drake.settings.resolution.resolve_loop) for another "
                "controller"
            )

    @staticmethod
    def of(config: SimulationConfig) -> ResolvedConfig:
        """``config`` (its "auto" settings already replaced) as a ResolvedConfig, without the groups of the
        controllers it does not run."""
        used = {path.split(".")[0] for path in controller_variant(config.controller).fields}
        values = {f.name: getattr(config, f.name) for f in dataclasses.fields(SimulationConfig)}
        values.update({name: None for name in CONTROLLER_GROUPS if name not in used})
        return ResolvedConfig(**values)


def setting_paths() -> list[str]:
    """Every setting's path: the top-level fields, then each group's as "group.field"."""
    out = []
    for f in dataclasses.fields(SimulationConfig):
        if f.name in GROUPS:
            out += [f"{f.name}.{g.name}" for g in dataclasses.fields(GROUPS[f.name])]
        else:
            out.append(f.name)
    return out


def setting_types() -> dict[str, object]:
    """Every setting's path and its type hint (a group's field's own)."""
    hints = typing.get_type_hints(SimulationConfig)
    out: dict[str, object] = {}
    for f in dataclasses.fields(SimulationConfig):
        if f.name in GROUPS:
            inner = typing.get_type_hints(GROUPS[f.name])
            out.update({f"{f.name}.{g.name}": inner[g.name] for g in dataclasses.fields(GROUPS[f.name])})
        else:
            out[f.name] = hints[f.name]
    return out


def with_settings(
    config: SimulationConfig, changes: dict, source: str = "settings", stacklevel: int = 3
) -> SimulationConfig:
    """``config`` with ``changes`` (a mapping of fields, groups, dotted paths such as "plant.ea_error", or
    an earlier release's flat keys, warned naming ``source``), checked as a new SimulationConfig."""
    if not changes:
        return config
    changes = nested(changes, source) if any(k in FLAT_KEYS or "." in k for k in changes) else dict(changes)
    top = {f.name for f in dataclasses.fields(SimulationConfig)}
    unknown = sorted(set(changes) - top)
    if unknown:
        close = difflib.get_close_matches(unknown[0], setting_paths(), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError(f"{source}: setting '{unknown[0]}': unknown{hint}")
    for name in list(changes):
        if name in GROUPS and isinstance(changes[name], dict):
            group = getattr(config, name)
            known = {f.name for f in dataclasses.fields(GROUPS[name])}
            input_checks.mapping(changes[name], f"{source}: field '{name}'", ConfigError, known)
            changes[name] = (GROUPS[name](**changes[name]) if group is None else
                             dataclasses.replace(group, **changes[name]))  # fmt: skip
    return dataclasses.replace(config, **changes)


def _group_from_dict(kind: type, values: dict, name: str, source: str):
    known = {f.name for f in dataclasses.fields(kind)}
    input_checks.mapping(values, f"{source}: field '{name}'", ConfigError, known)
    return kind(**values)


def _plain_values(value):
    if isinstance(value, dict):
        return {k: _plain_values(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain_values(v) for v in value]
    return value


_RANGES: dict[str, tuple[float, float, str]] = {
    "estimator_period": (0.0, 10.0, "s"),
    "feedforward_rate_hz": (0.0, 1e4, "Hz"),
}
"""The range [lo, hi] and unit of each numeric top-level setting (beyond it a value is a typo)."""
_AUTO_RANGES: dict[str, tuple[float, float, str]] = {
    "control_period": (1e-5, 1.0, "s"),  # 100 kHz at most: a servo drive's loop, not a typo's 1e-9
    "time_step": (1e-6, 1.0, "s"),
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
    """Every numeric setting's path and (lo, hi, lo_open): a value v is in range when lo <= v <= hi (lo < v
    when lo_open). "auto" settings are numbers in their ranges too, when given as numbers."""
    ranges = {name: (lo, hi, name in _POSITIVE) for name, (lo, hi, _) in _RANGES.items()}
    ranges.update({name: (lo, hi, name not in _CLOSED_LO) for name, (lo, hi, _) in _AUTO_RANGES.items()})
    ranges.update({path: (lo, hi, lo_open) for path, (lo, hi, _, lo_open) in GROUP_RANGES.items()})
    ranges["computed_torque.frequency_hz"] = (*CT_FREQUENCY_RANGE[:2], True)
    return ranges


def _auto_or_number(value, name: str, lo: float, hi: float, unit: str):
    if isinstance(value, str):
        if value != AUTO:
            raise ConfigError(f"field '{name}': expected a number or \"auto\", got {input_checks.short(value)}")
        return value
    return input_checks.number(value, f"field '{name}'", ConfigError, lo, hi, unit, lo_open=name not in _CLOSED_LO)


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


_POSITIVE = {"estimator_period", "feedforward_rate_hz"}
_CLOSED_LO = {"tension_margin", "control_period"}
"""The "auto" settings whose number may equal the low end of its range."""


def typed_text(data: object) -> str:
    """``data`` (as the strict loader read it) written back as YAML that PyYAML's 1.1 resolver, under Drake's
    ``yaml_load_typed``, reads to the same values: a string such as '1:30' or '010' is quoted, a float is
    written with its point. The two parses of a settings file cannot disagree."""
    return yaml.safe_dump(data, default_flow_style=True, width=2**16)


def config_from_dict(data: dict, source: str = "config") -> SimulationConfig:
    """A config from a mapping (groups as mappings; an earlier release's flat keys moved into their groups,
    warned); unknown keys and wrong types are errors naming ``source``."""
    input_checks.mapping(data, source, ConfigError, set(_TOP_KEYS) | set(FLAT_KEYS) | _DOTTED)
    data = nested(data, source)
    input_checks.mapping(data, source, ConfigError, set(_TOP_KEYS))
    try:
        groups = {
            name: _group_from_dict(GROUPS[name], value, name, source) if isinstance(value, dict) else value
            for name, value in data.items()
            if name in GROUPS
        }
        return SimulationConfig(**{**data, **groups})
    except ConfigError as e:
        message = str(e)
        raise ConfigError(message if message.startswith(f"{source}:") else f"{source}: {message}") from None


_TOP_KEYS = tuple(f.name for f in dataclasses.fields(SimulationConfig))
_DOTTED = {path for path in setting_paths() if "." in path}


def settings_schema(frozen: type) -> type:
    """A mutable dataclass with the fields, resolved types and defaults of ``frozen`` (its groups as schemas
    of their own), as yaml_load_typed fills."""
    hints = typing.get_type_hints(frozen)
    fields = []
    for f in dataclasses.fields(frozen):
        if dataclasses.is_dataclass(hints[f.name]):
            inner = settings_schema(hints[f.name])
            fields.append((f.name, inner, dataclasses.field(default_factory=inner)))
        else:
            fields.append((f.name, hints[f.name], dataclasses.field(default=f.default)))
    return dataclasses.make_dataclass(f"{frozen.__name__}File", fields)


def schema_values(schema: type, config: SimulationConfig):
    """``config`` as an instance of its ``schema`` (:func:`settings_schema`), e.g. as yaml_load_typed's
    defaults."""
    hints = typing.get_type_hints(schema)
    values = {}
    for f in dataclasses.fields(schema):
        value = getattr(config, f.name)
        values[f.name] = schema_values(hints[f.name], value) if dataclasses.is_dataclass(hints[f.name]) else value
    return schema(**values)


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
    (``data/settings/NAME.yaml``: ``seed``, ``seed_crossed``, ``building``), else the defaults; a build
    (``build``) plans with :data:`BUILD_TENSION_MARGIN` unless the shipped settings give a
    ``tension_margin``. Only a plain name (letters, digits, underscores) is looked up: a robot file's name
    is the user's, not a path.
    """
    name = str(getattr(robot, "name", robot))
    path = os.path.join(PRESET_SETTINGS_DIR, f"{name}.yaml")
    shipped = re.fullmatch(r"[A-Za-z0-9_]{1,80}", name) and os.path.exists(path)
    config = load_config(path) if shipped else SimulationConfig()
    if build and config.tension_margin == AUTO:
        config = config.replace(tension_margin=BUILD_TENSION_MARGIN)
    return config


def load_config(path: str, base: SimulationConfig | None = None) -> SimulationConfig:
    """Reads a settings YAML file, laid over ``base`` (default: the defaults, :class:`SimulationConfig`):
    what the file leaves out is ``base``'s, group by group; an empty file gives ``base``.

    The file is read and parsed by the strict loader of :mod:`cdpr_drake.common.input_checks`
    (size cap, UTF-8, unique keys, bounded nesting), its keys checked (an
    unknown one is named, with the nearest setting), then loaded by Drake's
    ``yaml_load_typed`` into the settings' dataclass and checked against the
    physical ranges.
    """
    max_bytes, max_nodes = input_checks.SETTINGS_FILE
    text = input_checks.read_text(path, ConfigError, max_bytes)
    data = input_checks.parse_yaml(text, path, ConfigError, max_nodes)
    base = base or SimulationConfig()
    if data is None:
        return base
    config_from_dict(data, path)  # keys, types and ranges on the values as read: "false" is text, 010 is ten
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SettingsRenamedWarning)  # warned once, just above
        data = nested(data, path)
    try:
        loaded = yaml_load_typed(schema=_SCHEMA, data=typed_text(data), defaults=schema_values(_SCHEMA, base))
    except OverflowError:  # a huge whole number: the strict check names the field and its range
        raise ConfigError(f"{path}: a number is beyond the range of a float") from None
    except (RuntimeError, ValueError, TypeError) as e:
        raise ConfigError(f"{path}: {_plain(str(e))}") from None
    return config_from_dict(dataclasses.asdict(loaded), path)
