"""A run's control loop: its "auto" settings resolved from the robot's model, and checked before the run.

:func:`checked_loop` is what every station calls: the cable step from the
robot's fastest modes, the gains of the chosen controller (the PID designed by
:func:`cdpr_drake.control.design.design_pid`, or the computed-torque
controller's from its natural frequency), and the sampled loop checked at the
plan's poses, refused when unstable or short of gain margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.control.design import (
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
from cdpr_drake.settings.simulation import ResolvedConfig, SimulationConfig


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
    """

    config: ResolvedConfig
    gains: LoopGains
    reports: tuple[LoopReport, ...]
    stable_step: float
    poses: np.ndarray
    design: PidDesign | None = None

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
        else:  # the design's own choice: a faster control rate or another controller
            advice = (
                "the design finds no gains that hold it at this control period: try a shorter control_period, or "
                "another controller"
            )
        raise ConfigError(
            f"the {c.controller} loop of '{robot.name}' {state} at pose "
            f"[{', '.join(f'{v:.4g}' for v in worst.pose)}] (spectral radius {worst.spectral_radius:.4f}); {advice}"
        )
    return setup


def robot_argument(robot: CableRobot) -> str:
    """What ``--robot`` takes for ``robot`` in a hint: a preset's name, else a placeholder for its file (a
    robot file's ``name:`` is not a file the command could open)."""
    return robot.name if robot.name in PRESETS else "<its robot file>"


def resolve_loop(robot: CableRobot, config, poses: np.ndarray) -> ResolvedLoop:
    """:func:`checked_loop` without the refusal of an unstable loop (a refused step still raises)."""
    poses = np.atleast_2d(np.asarray(poses, float))
    ea_scale = 1.0 + config.plant.ea_error
    if config.tension_margin == "auto":
        config = config.replace(tension_margin=auto_tension_margin(robot))
    tensions = static_tensions(robot, poses, float(config.tension_margin))  # the loop's equilibria
    held = np.all(np.isfinite(tensions), axis=1)  # a pose no tensions hold has no equilibrium to check
    if not held.any():
        raise ConfigError(f"robot '{robot.name}': no tensions within its limits hold the platform at the plan's poses")
    poses, tensions = poses[held], tensions[held]
    stable = largest_stable_step(robot, poses, ea_scale, tensions)
    if config.time_step == "auto":
        config = config.replace(time_step=auto_time_step(config.control_period, stable))
    elif config.time_step > stable:
        auto = auto_time_step(config.control_period, stable)
        raise ConfigError(
            f"time_step {config.time_step:g} s: the cables and spools of '{robot.name}' are unstable at this step "
            f"(the largest stable step is {stable:.3g} s; time_step: auto takes {auto:.3g} s)"
        )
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
