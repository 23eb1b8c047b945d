"""The cable controllers as typed variants: one :class:`ControllerVariant` per controller, in one registry.

A variant is everything the toolkit knows of a controller: its name, the settings it reads, how its gains
are designed from the robot's model and checked (:attr:`ControllerVariant.design`), the Diagram that runs
it (:attr:`ControllerVariant.builder`, a ``module:function`` loaded by the diagrams part, so that this
module holds no Diagram), what ``metrics.json`` reports of it and what ``cdpr-drake tune`` writes and
prints. Every list of controller names (the settings' check, the command line's choices, the docs' table)
is :func:`controller_names`.

The built-in variants are ``pid`` (the paper's cable-space PID with feed-forward) and ``computed_torque``.
A controller from outside the package is named by its import path, ``package.module:NAME``, where ``NAME``
is a :class:`ControllerVariant`: :func:`controller_variant` imports the module and registers it, so the
same name in a settings file, on the command line, in a sweep or in a Dask worker finds it.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from cdpr_drake.common.errors import CdprError, ConfigError
from cdpr_drake.common.input_checks import short
from cdpr_drake.control.computed_torque import TaskGains, computed_torque_gains, natural_frequency
from cdpr_drake.control.design import (
    LoopGains,
    LoopReport,
    PidDesign,
    PidGains,
    analyse,
    check_loop,
    design_pid,
    linear_plants,
)
from cdpr_drake.model.robot import CableRobot

AUTO = "auto"


@dataclass(frozen=True)
class ControllerDesign:
    """A controller's gains resolved for one run and its loop checked.

    Attributes:
        config: the settings with the controller's own "auto" fields replaced by numbers.
        gains: the loop's linear gains on the encoders, as :func:`cdpr_drake.control.design.analyse` takes.
        reports: the sampled loop at each checked pose.
        design: the PID design when the PID's gains were designed (else None).
    """

    config: Any
    gains: LoopGains
    reports: tuple[LoopReport, ...]
    design: PidDesign | None = None


DesignFunction = Callable[[CableRobot, Any, np.ndarray, np.ndarray], ControllerDesign]
"""design(robot, config, poses (K, 6), tensions (K, n)) -> ControllerDesign: the gains and the loop at the
poses, from settings whose cable step, encoders and tension margin are already resolved."""


@dataclass(frozen=True)
class ControllerVariant:
    """One cable controller: everything the settings, the loop, the metrics and ``tune`` need of it.

    Attributes:
        name: its name in the docs and tables. The settings' ``controller`` field and ``--controller`` take
            a built-in's name ("pid"), and a controller of your own by its import path
            (``package.module:NAME``): that path is its key in the registry and in messages.
        summary: one line for the docs' table and the command line's help.
        fields: the settings it reads beyond the loop's common ones, by path in
            :class:`cdpr_drake.settings.simulation.SimulationConfig` ("pid.kp", "computed_torque.damping");
            ``tune`` designs them anew and writes them.
        design: its gains designed (where "auto") and its loop checked (:data:`DesignFunction`). Settings
            the user gave as numbers are kept as given (``tune`` writes the designed ones back as numbers,
            and ``simulate --config`` hands them to the design again).
        builder: ``module:function`` (or the function) building its Diagram,
            function(robot, config, space, corrected, theta0) -> System with the inputs it reads
            (named as :data:`cdpr_drake.diagrams.controllers.CONTROLLER_INPUTS`) and the output
            ``spool_torque`` (n; N m).
        spaces: the plan spaces it follows ("task", "cable").
        precomputed_ik: it can follow the IK sampled before the run (``ik: precomputed``).
        describe: the lines ``tune`` prints of its resolved gains, describe(config, design) -> list[str].
    """

    name: str
    summary: str
    fields: tuple[str, ...]
    design: DesignFunction
    builder: str | Callable
    spaces: tuple[str, ...] = ("task", "cable")
    precomputed_ik: bool = False
    describe: Callable[[Any, PidDesign | None], list[str]] | None = None

    def gains_of(self, config) -> dict:
        """Its resolved settings by group (``metrics.json``'s ``gains``, ``tune``'s file: ``{"pid": {"kp":
        [...]}}``): one list per cable for the per-cable gains, one number otherwise."""
        out: dict = {}
        for path in self.fields:
            value = config.get(path)
            group, _, name = path.rpartition(".")
            target = out.setdefault(group, {}) if group else out
            target[name] = [float(v) for v in np.atleast_1d(value)] if path in PER_CABLE else value
        return out


PER_CABLE = ("pid.kp", "pid.ki", "pid.kd")
"""The settings that are one value per cable once resolved."""


def per_cable(value, designed: np.ndarray, name: str, n: int) -> np.ndarray:
    """(n,) the gain ``name``: ``designed`` where "auto", one number for every cable, or one per cable."""
    if value == AUTO:
        return designed
    array = np.broadcast_to(np.asarray(value, float), (n,)) if np.ndim(value) == 0 else np.asarray(value, float)
    if array.shape != (n,):
        raise ConfigError(f"field '{name}': {array.size} gains for a robot of {n} cables")
    return np.array(array, float)


def design_pid_loop(robot: CableRobot, config: Any, poses: np.ndarray, tensions: np.ndarray) -> ControllerDesign:
    """The PID's gains (designed by :func:`cdpr_drake.control.design.design_pid` where "auto") and its loop."""
    n = robot.n_cables
    given = (config.pid.kp, config.pid.ki, config.pid.kd)
    design = design_pid(robot, config, poses, tensions) if AUTO in given else None
    kp, ki, kd = (
        per_cable(config.get(path), getattr(design.gains, path[4:]) if design else np.zeros(n), path, n)
        for path in PER_CABLE
    )
    try:
        gains = config.pid.replace(kp=tuple(kp.tolist()), ki=tuple(ki.tolist()), kd=tuple(kd.tolist()))
        config = config.replace(pid=gains)
    except ConfigError as e:
        if design is None:
            raise
        raise ConfigError(
            f"the gains designed for robot '{robot.name}' are beyond the settings' ranges ({e}): its winches "
            f"(rotor_inertia up to {np.max(robot.rotor_inertia):.4g} kg m^2, spool_radius "
            f"{np.min(robot.spool_radius):.4g} m) need gains no cable controller here takes; check those fields"
        ) from None
    gains = PidGains(kp, ki, kd).loop()
    all_auto = all(g == AUTO for g in given)
    reports = design.reports if design is not None and all_auto else check_loop(robot, config, gains, poses, tensions)
    return ControllerDesign(config, gains, tuple(reports), design)


def design_computed_torque_loop(robot: CableRobot, config, poses: np.ndarray, tensions: np.ndarray) -> ControllerDesign:
    """The computed-torque controller's inner PD (the PID's kp and kd, designed or given; no integral), its
    natural frequency where "auto" (:func:`cdpr_drake.control.computed_torque.natural_frequency`, which also
    sets ct_regularization), and its loop, linearised at each pose."""
    pid = design_pid_loop(robot, config, poses, tensions)
    config = pid.config.replace(pid=pid.config.pid.replace(ki=tuple(0.0 for _ in range(robot.n_cables))))
    if config.computed_torque.frequency_hz == AUTO:
        omega, lam = natural_frequency(
            robot, config, poses, np.asarray(config.pid.kp), np.asarray(config.pid.kd), tensions
        )
        ct = config.computed_torque.replace(frequency_hz=omega / (2 * np.pi), regularization=lam)
        config = config.replace(computed_torque=ct)
    task = TaskGains.from_config(config)
    gains_at = [computed_torque_gains(robot, pose, task) for pose in poses]
    plants = linear_plants(robot, poses, 1.0 + config.plant.ea_error, tensions)
    reports = tuple(analyse(p, g, config) for p, g in zip(plants, gains_at, strict=True))
    return ControllerDesign(config, gains_at[0], reports, pid.design)


def _describe_pid(config, design: PidDesign | None) -> list[str]:
    lines = []
    for path in PER_CABLE:
        values = np.asarray(config.get(path))
        lines.append(f"  {path}: {values.min():.4g} .. {values.max():.4g} (one per cable)")
    if design is not None:
        lines.append(f"  servo bandwidth {design.bandwidth / (2 * np.pi):.2f} Hz, damping {design.damping:g}")
    return lines


def _describe_computed_torque(config, design: PidDesign | None) -> list[str]:
    ct = config.computed_torque
    return [f"  natural frequency {float(ct.frequency_hz):.3g} Hz, damping ratio {ct.damping:g}"]


PID = ControllerVariant(
    name="pid",
    summary="the paper's cable-space PID on the spool angles, with the planned tensions' feed-forward",
    fields=PER_CABLE,
    design=design_pid_loop,
    builder="cdpr_drake.diagrams.controllers:make_pid_controller",
    precomputed_ik=True,
    describe=_describe_pid,
)
COMPUTED_TORQUE = ControllerVariant(
    name="computed_torque",
    summary="a task-space PD through the platform's inertia, tensions by the tension distribution (task space)",
    fields=(
        "pid.kp",
        "pid.kd",
        "computed_torque.frequency_hz",
        "computed_torque.damping",
        "computed_torque.regularization",
    ),
    design=design_computed_torque_loop,
    builder="cdpr_drake.diagrams.controllers:make_computed_torque_controller",
    spaces=("task",),
    describe=_describe_computed_torque,
)


def run_design(
    variant: ControllerVariant, robot: CableRobot, config: Any, poses: np.ndarray, tensions: np.ndarray
) -> ControllerDesign:
    """``variant``'s design at ``poses``, checked: a design that fails, returns something else than a
    :class:`ControllerDesign`, leaves one of its fields "auto", gives no reports or no ``LoopGains`` is one
    ConfigError naming the controller (a user's design's mistake, not the package's)."""
    name = config.controller
    unknown = [field for field in variant.fields if not isinstance(field, str) or not _names_setting(config, field)]
    if unknown:
        raise ConfigError(f"controller {short(name)}: its fields name no setting: {', '.join(map(str, unknown))}")
    try:
        designed = variant.design(robot, config, poses, tensions)
    except CdprError:
        raise
    except Exception as e:  # the variant's own code
        raise ConfigError(f"controller {short(name)}: its design failed: {type(e).__name__}: {str(e)[:200]}") from None
    if not isinstance(designed, ControllerDesign):
        raise ConfigError(
            f"controller {short(name)}: its design returned {type(designed).__name__}, not a ControllerDesign"
        )
    left = [field for field in variant.fields if isinstance(designed.config.get(field), str)]
    if left:
        raise ConfigError(f'controller {short(name)}: its design left {", ".join(left)} unresolved ("auto")')
    if not isinstance(designed.gains, LoopGains):
        raise ConfigError(
            f"controller {short(name)}: its design's gains are {type(designed.gains).__name__}, not LoopGains"
        )
    if not designed.reports or not all(isinstance(r, LoopReport) for r in designed.reports):
        raise ConfigError(f"controller {short(name)}: its design gave no LoopReport of the loop at the poses")
    return designed


def _names_setting(config: Any, path: str) -> bool:
    try:
        config.get(path)
    except ConfigError:
        return False
    return True


_REGISTRY: dict[str, ControllerVariant] = {v.name: v for v in (PID, COMPUTED_TORQUE)}
_SPEC = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_]\w*")


def register(variant: ControllerVariant, name: str | None = None) -> ControllerVariant:
    """Adds ``variant`` to the registry under ``name`` (default: its own); returns it.

    A name registered here is known in this process only: a subprocess or a Dask worker finds a variant by
    its import path (``package.module:NAME``, :func:`controller_variant`), which registers it where it is
    named. Raises ConfigError for something that is no :class:`ControllerVariant`, for "custom" (the
    name a user's System has in the metrics) and for a name that another variant holds.
    """
    if not isinstance(variant, ControllerVariant):
        kind = f"the class {variant.__name__}" if isinstance(variant, type) else f"a {type(variant).__name__}"
        raise ConfigError(
            f"controller {short(name or variant)}: {kind}, not a ControllerVariant (a factory of a System goes "
            "in a scenario's controller: or a sweep's controller_factory)"
        )
    key = name or variant.name
    if key == "custom":
        raise ConfigError("controller 'custom': the name metrics.json gives a user's System; register it otherwise")
    held = _REGISTRY.get(key)
    if held is not None and held is not variant:
        raise ConfigError(f"controller {key!r}: another controller is registered under that name")
    _REGISTRY[key] = variant
    return variant


def controller_names() -> tuple[str, ...]:
    """The registered controllers' names, the built-in ones first."""
    return tuple(_REGISTRY)


def import_user_module(spec: str, module_name: str) -> ModuleType:
    """The user's module ``module_name`` (named in ``spec``, ``package.module:NAME``), imported.

    Raises ConfigError naming the spec for a module not on the Python path, and for one that fails at
    import, its error shown as the user's, not the project's.
    """
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        raise ConfigError(
            f"controller {short(spec)}: no module {short(e.name or module_name)} on the Python path"
        ) from None
    except Exception as e:  # the user's module failed at import: their error, shown as theirs
        raise ConfigError(
            f"controller {short(spec)}: importing {module_name} failed: {type(e).__name__}: {e}"
        ) from None


def controller_variant(name: object) -> ControllerVariant:
    """The variant named ``name``: a registered name, or ``package.module:NAME`` (imported and registered).

    Raises ConfigError naming the choices for an unknown name, and naming the spec for a module that is
    missing or fails at import, or an attribute that is missing or no :class:`ControllerVariant`.
    """
    if isinstance(name, str) and name in _REGISTRY:
        return _REGISTRY[name]
    if not isinstance(name, str) or not _SPEC.fullmatch(name):
        raise ConfigError(
            f"field 'controller': {short(name)} is none of {', '.join(controller_names())} "
            "(a controller of your own: package.module:NAME, NAME a ControllerVariant)"
        )
    module_name, _, attribute = name.partition(":")
    module = import_user_module(name, module_name)
    if not hasattr(module, attribute):
        raise ConfigError(f"controller {short(name)}: {module_name} has no {short(attribute)}")
    return register(getattr(module, attribute), name)


__all__ = [
    "COMPUTED_TORQUE",
    "PER_CABLE",
    "PID",
    "ControllerDesign",
    "ControllerVariant",
    "DesignFunction",
    "controller_names",
    "controller_variant",
    "design_computed_torque_loop",
    "design_pid_loop",
    "import_user_module",
    "per_cable",
    "register",
]
