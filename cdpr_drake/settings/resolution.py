"""A run's control loop: its "auto" settings resolved from the robot's model, and checked before the run.

:func:`checked_loop` is what every station calls: the cable step from the
robot's fastest modes, the gains of the chosen controller (the PID designed by
:func:`cdpr_drake.control.design.design_pid`, or the computed-torque
controller's from its natural frequency), and the sampled loop checked at the
plan's poses, refused when unstable or short of gain margin.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.control.design import (
    GAIN_MARGIN,
    REFUSE_MARGIN,
    LoopGains,
    LoopReport,
    PidDesign,
    auto_time_step,
    largest_stable_step,
)
from cdpr_drake.kinematics.loop_closure import inverse_kinematics
from cdpr_drake.model.presets import PRESETS
from cdpr_drake.model.robot import GRAVITY_W, CableRobot
from cdpr_drake.planning.feedforward import static_tensions
from cdpr_drake.settings.controllers import controller_variant, run_design
from cdpr_drake.settings.simulation import AUTO_CONTROL_PERIODS, ResolvedConfig, SimulationConfig


@dataclass(frozen=True)
class RateTrial:
    """One control rate ``control_period: auto`` tried: its period (s), whether its loop met the targets,
    was stable, its gain margin and least platform and other damping over the poses, and why it had no
    loop (``note``; "" when it had one)."""

    period: float
    met: bool
    stable: bool
    gain_margin: float
    platform_damping: float
    other_damping: float
    note: str = ""

    def as_dict(self) -> dict:
        return {
            "rate_hz": 1.0 / self.period,
            "met": self.met,
            "stable": self.stable,
            "gain_margin": self.gain_margin,
            "platform_damping": self.platform_damping,
            "other_damping": self.other_damping,
            **({"note": self.note} if self.note else {}),
        }


@dataclass(frozen=True)
class ResolvedLoop:
    """A run's loop, resolved from its settings and checked at the plan's poses.

    Attributes:
        config: the settings with every "auto" replaced by its number (time_step, the gains as one
            tuple per cable, tracking_tolerance, computed_torque.frequency_hz): a ResolvedConfig, which
            cannot say "auto".
        gains: the loop's linear gains on the encoders (the PID's diagonal, or the computed-torque
            controller's linearisation).
        reports: the loop at each checked pose.
        stable_step: the largest stable cable step (s).
        poses: (K, 6) the checked poses.
        design: the PID design when gains were "auto" (else None).
        rates: with ``control_period: auto``, every rate tried (:class:`RateTrial`), slowest first; else ().
        rate_choice: why the rate taken was (with "auto"; else "").
    """

    config: ResolvedConfig
    gains: LoopGains
    reports: tuple[LoopReport, ...]
    stable_step: float
    poses: np.ndarray
    design: PidDesign | None = None
    rates: tuple[RateTrial, ...] = ()
    rate_choice: str = ""

    @property
    def met(self) -> bool:
        """Every damping and margin target met at every checked pose."""
        return all(r.ok for r in self.reports)

    @property
    def worst(self) -> LoopReport:
        """The report with the smallest gain margin (then the least damping)."""
        return min(self.reports, key=lambda r: (r.gain_margin, r.least_damped.damping))


def check_poses(robot: CableRobot, poses: np.ndarray, count: int = 5) -> np.ndarray:
    """Up to ``count`` poses of ``poses`` (T, 6) that span them: the first, the last, and the extremes in x, y, z."""
    poses = np.atleast_2d(np.asarray(poses, float))
    picks = [0, poses.shape[0] - 1]
    for axis in range(3):
        picks += [int(np.argmin(poses[:, axis])), int(np.argmax(poses[:, axis]))]
    out: list[np.ndarray] = []
    scale = 1e-3 * max(float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0])), 1e-9)
    for k in picks:
        if all(np.linalg.norm(poses[k, :3] - p[:3]) > scale or np.abs(poses[k, 3:] - p[3:]).max() > 1e-3 for p in out):
            out.append(poses[k])
        if len(out) == count:
            break
    return np.array(out)


def tracking_tolerance(robot: CableRobot, config) -> float:
    """The run's position-error tolerance (m): the setting, or 1e-3 of the frame's diagonal when "auto"."""
    if config.tracking_tolerance != "auto":
        return float(config.tracking_tolerance)
    return 1e-3 * float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0]))


TAUT_FRACTION = 0.1
"""With ``tension_margin: auto`` every planned tension is at least this fraction of the platform's weight."""


def auto_tension_margin(robot: CableRobot) -> float:
    """The feed-forward's tension margin (N) when "auto": enough that every planned tension is at least
    :data:`TAUT_FRACTION` of the platform's weight (a robot whose f_min is 0 would otherwise plan slack
    cables; a floor tied to f_max instead pulls an oversized robot's cables against each other so hard that
    their geometric stiffness turns the platform over)."""
    weight = robot.mass * float(np.linalg.norm(GRAVITY_W))
    return float(max(0.0, np.max(TAUT_FRACTION * weight - robot.f_min)))


MIN_ENCODER_COUNTS = 4096
"""The coarsest encoder ``encoder_counts: auto`` chooses (12 bits)."""
MAX_ENCODER_COUNTS = 2**24
"""The finest (24 bits)."""


def auto_encoder_counts(robot: CableRobot, poses: np.ndarray, tensions: np.ndarray) -> int:
    """Counts per turn (a power of two) whose length step 2 pi rho / counts is at most a tenth of the smallest
    cable stretch l f / EA at ``poses`` (K, 6) under ``tensions`` (K, n), within [4096, 2^24]."""
    stretch = [
        inverse_kinematics(robot, pose) * np.maximum(f, robot.f_min) / robot.cable_EA
        for pose, f in zip(np.atleast_2d(poses), np.atleast_2d(tensions), strict=True)
    ]
    step = 0.1 * max(float(np.min(stretch)), 1e-12)
    counts = float(np.max(2 * np.pi * robot.spool_radius / step))
    return int(min(max(2 ** math.ceil(math.log2(max(counts, 1.0))), MIN_ENCODER_COUNTS), MAX_ENCODER_COUNTS))


def checked_loop(robot: CableRobot, config, poses: np.ndarray) -> ResolvedLoop:
    """Resolves ``config``'s "auto" settings for ``robot`` and checks the loop at ``poses`` (K, 6).

    Raises ConfigError, naming the largest stable step, for a ``time_step`` the
    robot's fastest modes make unstable; and, naming the pose and the margin, for
    gains whose loop is unstable or has a gain margin below :data:`REFUSE_MARGIN`.
    """
    setup = resolve_loop(robot, config, poses)
    worst = setup.worst
    if not worst.stable or worst.gain_margin < REFUSE_MARGIN:
        c = setup.config
        state = (
            "is unstable" if not worst.stable else f"has a gain margin of {worst.gain_margin:.2f} < {REFUSE_MARGIN:g}"
        )
        defaults = SimulationConfig()
        given = [
            path
            for path in controller_variant(c.controller).fields
            if config.get(path) not in ("auto", defaults.get(path))
        ]
        if given:  # the user's numbers: the design would choose them
            advice = (
                f"design them with: cdpr-drake tune --robot {robot_argument(robot)} --controller {c.controller} --out "
                f"settings.yaml (the given {', '.join(given)} are the ones refused)"
            )
        elif setup.rates:  # control_period auto tried every rate up to 10 kHz (or up to what time_step allows)
            rate = 1 / c.number("control_period")
            limit = (
                "10 kHz" if rate >= 1 / AUTO_CONTROL_PERIODS[-1] - 1e-6 else f"{rate:g} Hz (time_step limits the rates)"
            )
            advice = (
                f"it needs more than {limit}: at {rate:g} Hz, the fastest tried, the loop {state} "
                f"(the rates tried: {', '.join(f'{1 / t.period:g} Hz' for t in setup.rates)}); try another controller"
            )
        else:  # the design's own choice at the user's rate: a faster control rate or another controller
            rate = 1 / c.number("control_period")
            advice = (
                f"the design finds no gains that hold it at {rate:g} Hz: try control_period: auto (the design tries "
                "1 to 10 kHz), or another controller"
            )
        mode = worst.least_damped
        cause = f"{mode.hz:.3g} Hz at damping {mode.damping:.3f}" + (f", {mode.words()}" if mode.words() else "")
        raise ConfigError(
            f"the {c.controller} loop of '{robot.name}' {state} at pose "
            f"[{', '.join(f'{v:.4g}' for v in worst.pose)}] (spectral radius {worst.spectral_radius:.4f}; its least "
            f"damped mode {cause}); {advice}"
        )
    return setup


def robot_argument(robot: CableRobot) -> str:
    """What ``--robot`` takes for ``robot`` in a hint: a preset's name, else a placeholder for its file (a
    robot file's ``name:`` is not a file the command could open)."""
    return robot.name if robot.name in PRESETS else "<its robot file>"


def resolve_loop(robot: CableRobot, config, poses: np.ndarray) -> ResolvedLoop:
    """:func:`checked_loop` without the refusal of an unstable loop (a refused step still raises).

    With ``control_period: auto`` the loop is designed at each of :data:`AUTO_CONTROL_PERIODS` (1 to
    10 kHz, slowest first) and the run takes the slowest whose loop meets the damping and margin targets at
    every pose; where none does, the slowest that is stable with the gain margin (>= 2), else the slowest
    with the refusal's margin (>= 1.5), else 10 kHz's (which :func:`checked_loop` refuses, naming it).
    ``ResolvedLoop.rates`` holds every rate tried and ``rate_choice`` why the one taken was.
    """
    config, poses, tensions, stable = _equilibria(robot, config, poses)
    if config.control_period != "auto":
        return _resolve_at(robot, config, poses, tensions, stable)
    trials: list[RateTrial] = []
    setups: list[ResolvedLoop] = []
    periods = [p for p in AUTO_CONTROL_PERIODS if config.time_step == "auto" or _multiple(p, float(config.time_step))]
    if not periods:
        raise ConfigError(
            f"control_period auto: no rate from 1 to 10 kHz is a whole multiple of time_step {config.time_step:g} s; "
            "give the control_period"
        )
    limited = periods[-1] != AUTO_CONTROL_PERIODS[-1]
    top = f"{1 / periods[-1]:g} Hz (time_step limits the rates)" if limited else "10 kHz"
    for k, period in enumerate(periods):
        try:
            setup = _resolve_at(robot, config.replace(control_period=period), poses, tensions, stable, events=False)
        except ConfigError as e:
            if k == 0:  # at the slowest rate: the settings' own mistake (a gain list of the wrong length, ...)
                raise
            trials.append(RateTrial(period, False, False, 0.0, float("nan"), float("nan"), str(e)[:200]))
            continue  # at a faster rate, e.g. gains its design makes beyond the settings' ranges
        worst = setup.worst
        platform = min(r.platform_damping for r in setup.reports)
        other = min(r.other_damping for r in setup.reports)
        trials.append(RateTrial(period, setup.met, worst.stable, worst.gain_margin, platform, other))
        setups.append(setup)
        if setup.met:
            return _chosen(setup, trials, "the slowest rate whose loop meets the damping and margin targets")
    for threshold, why in (
        (GAIN_MARGIN, f"no rate up to {top} meets the damping targets; the slowest stable with gain margin >= 2"),
        (REFUSE_MARGIN, f"no rate up to {top} has gain margin 2; the slowest with >= {REFUSE_MARGIN:g}"),
    ):
        for setup in setups:
            if setup.worst.stable and setup.worst.gain_margin >= threshold:
                return _chosen(setup, trials, why)
    return _chosen(setups[-1], trials, f"no rate up to {top} holds the loop")


def _multiple(period: float, step: float) -> bool:
    ratio = period / step
    return round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * ratio


def _chosen(setup: ResolvedLoop, trials: list[RateTrial], why: str) -> ResolvedLoop:
    """The rate search's choice, with the rates it tried; its log and estimator periods checked against its
    cable step (a period no multiple of it is the user's to change, not a reason to go faster)."""
    setup.config.check_event_periods()
    return dataclasses.replace(setup, rates=tuple(trials), rate_choice=why)


def _equilibria(robot: CableRobot, config, poses: np.ndarray):
    """(config with its tension margin resolved, the poses (K, 6) some tensions hold, their static tensions
    (K, n), the largest stable cable step (s)): what does not depend on the control rate. Refuses a pose set
    no tensions hold and a given cable step beyond the stable one."""
    poses = np.atleast_2d(np.asarray(poses, float))
    if config.tension_margin == "auto":
        config = config.replace(tension_margin=auto_tension_margin(robot))
    tensions = static_tensions(robot, poses, float(config.tension_margin))  # the loop's equilibria
    held = np.all(np.isfinite(tensions), axis=1)  # a pose no tensions hold has no equilibrium to check
    if not held.any():
        raise ConfigError(f"robot '{robot.name}': no tensions within its limits hold the platform at the plan's poses")
    poses, tensions = poses[held], tensions[held]
    stable = largest_stable_step(robot, poses, 1.0 + config.plant.ea_error, tensions)
    if config.time_step != "auto" and config.time_step > stable:
        period = config.longest_period()
        raise ConfigError(
            f"time_step {config.time_step:g} s: the cables and spools of '{robot.name}' are unstable at this step "
            f"(the largest stable step is {stable:.3g} s; time_step: auto takes {auto_time_step(period, stable):.3g} s)"
        )
    return config, poses, tensions, stable


def _resolve_at(
    robot: CableRobot, config, poses: np.ndarray, tensions: np.ndarray, stable: float, events: bool = True
) -> ResolvedLoop:
    """The loop resolved at one control period (``config.control_period`` a number), at ``poses`` (K, 6)
    held by ``tensions`` (K, n), with the largest stable cable step ``stable`` (s); ``events``: check the
    log and estimator periods against the cable step here (the rate search checks its choice's)."""
    if config.time_step == "auto":
        config = config.replace(time_step=auto_time_step(config.control_period, stable))
    if events:
        config.check_event_periods()
    if config.encoders.counts == "auto":
        config = config.replace(encoders=config.encoders.replace(counts=auto_encoder_counts(robot, poses, tensions)))
    if config.tracking_tolerance == "auto":
        config = config.replace(tracking_tolerance=tracking_tolerance(robot, config))
    designed = run_design(controller_variant(config.controller), robot, config, poses, tensions)
    gains, reports, design = designed.gains, designed.reports, designed.design
    return ResolvedLoop(ResolvedConfig.of(designed.config), gains, reports, stable, poses, design)


__all__ = [
    "MAX_ENCODER_COUNTS",
    "MIN_ENCODER_COUNTS",
    "TAUT_FRACTION",
    "ResolvedLoop",
    "auto_encoder_counts",
    "auto_tension_margin",
    "check_poses",
    "checked_loop",
    "resolve_loop",
    "robot_argument",
    "tracking_tolerance",
]
