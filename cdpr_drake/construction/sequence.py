"""The build sequence: pick, carry, place every brick; a mortar pass before each course after the first.

The end effector carries a gripper on a vertical tool of ``tool_length``
below the platform's bottom face; the gripper holds a brick by its top face,
so a held brick's centre is at p_PoBo_P = (0, 0, z_bottom - tool_length -
h / 2) with z_bottom the platform box's bottom (P's z). The platform keeps
its orientation level (the seed robot holds at most 1.7 deg of yaw against
gravity): the supply station, a feeder with a turntable, presents each
brick already turned to its wall's heading.

For each brick, straight stop-to-stop lines, each timed by :func:`cdpr_drake.planning.timing.time_optimal`
(``timing="optimal"``: the fastest timing within the tension margin and the winches' limits, the slow
approaches and the mortar bead at most at their speeds) or by hand (``timing="hand"``: quintic time
scaling at the settings' speed and acceleration):
    above supply -> down to the brick -> grip -> lift -> over the target at
    travel height -> down (slowly for the last ``approach_height``) -> settle
    -> release -> up -> back above the supply.
Before each course after the first the gripper's nozzle traces a mortar bead
along every run of the course below, at one joint above its top.
The travel height keeps the carried brick ``clearance`` above the course
being laid; :func:`check_build` verifies that, that no cable touches a brick
and that every move passes :func:`cdpr_drake.planning.checks.check_trajectory`
with the brick's mass carried.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common.errors import PlanError, TrajectoryError
from cdpr_drake.construction.build_settings import FULL_SIZE_BRICK, FULL_SIZE_SETTINGS, BuildSettings
from cdpr_drake.construction.layout import Brick, Course, Run, lay_bricks
from cdpr_drake.construction.plan import BuildingPlan
from cdpr_drake.kinematics.loop_closure import inverse_kinematics
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.timing import Timing, TimingLimits, time_optimal
from cdpr_drake.planning.trajectories import stop_and_go_path, with_space
from cdpr_drake.statics.payload import PayloadSchedule
from cdpr_drake.statics.workspace import capacity_margin, pose_inside_frame


def settings_for(plan: BuildingPlan) -> BuildSettings:
    """The build settings for a plan: by its brick's size (:data:`FULL_SIZE_SETTINGS` for full-size bricks,
    else the defaults, the seed robot's 1:5 bricks), with the plan's own ``build:`` section over them."""
    base = FULL_SIZE_SETTINGS if plan.brick.length >= FULL_SIZE_BRICK else BuildSettings()
    changes: dict[str, Any] = dict(plan.build)
    return dataclasses.replace(base, **changes) if changes else base


@dataclass(frozen=True)
class Move:
    """One straight stop-to-stop line of the sequence, from pose0 at t0 to pose1 at t1."""

    kind: str  # "descend_pick", "approach_pick", "grip", "lift", "travel", "descend", "approach", "settle", "release",
    # "retreat", "return", "bead_travel", "bead_descend", "bead", "bead_lift", "hold"
    t0: float
    t1: float
    pose0: np.ndarray
    pose1: np.ndarray
    brick: Brick | None = None
    carrying: bool = False
    run: Run | None = None

    @property
    def label(self) -> str:
        if self.brick is not None:
            b = self.brick
            return f"layer {b.layer + 1} brick {b.index} (wall {b.wall} segment {b.segment}) {self.kind}"
        if self.run is not None:
            return f"mortar bead on {self.run.segment.label} {self.kind}"
        return self.kind


@dataclass(frozen=True)
class Bead:
    """A mortar bead along a run of a course, traced from t_start to t_end; its top at z_top (m)."""

    run: Run
    layer: int  # the course it lies on
    t_start: float
    t_end: float
    z_bottom: float
    thickness: float


@dataclass
class BuildSequence:
    """The planned build: courses, moves, the whole pose trajectory and the payload schedule."""

    plan: BuildingPlan
    settings: BuildSettings
    courses: list[Course]
    bricks: list[Brick]  # in laying order
    moves: list[Move]
    trajectory: PiecewisePolynomial  # 6 rows [p_WPo; rpy]
    payload: PayloadSchedule  # brick k carried from pick_times[k] to release_times[k]
    pick_times: np.ndarray
    release_times: np.ndarray
    beads: list[Bead]
    supply: np.ndarray  # (2,) m
    p_PoBo_P: np.ndarray  # (3,) a held brick's centre in P

    @property
    def duration(self) -> float:
        return self.trajectory.end_time() - self.trajectory.start_time()

    @property
    def mortar_length(self) -> float:
        return float(sum(b.run.length for b in self.beads))

    def move_at(self, t: float) -> Move:
        starts = np.array([m.t0 for m in self.moves])
        return self.moves[max(int(np.searchsorted(starts, t, side="right")) - 1, 0)]


def hand_duration(distance: float, speed: float, acceleration: float, minimum: float) -> float:
    """Quintic time scaling: peak speed 1.875 d / T, peak acceleration 5.7735 d / T^2."""
    return max(1.875 * distance / speed, np.sqrt(5.7735 * distance / acceleration), minimum)


def platform_z(robot: CableRobot, settings: BuildSettings, z_jaws: float) -> float:
    """The platform origin's height (m) that puts the gripper's jaws at z_jaws."""
    return float(z_jaws + settings.tool_length - robot.platform_box[0][2])


def travel_z(robot: CableRobot, plan: BuildingPlan, settings: BuildSettings, layer: int) -> float:
    """The platform's height (m) while laying ``layer`` (from 0) travels: the carried brick's bottom
    ``clearance`` above the course's top, and above the feeder's brick when it leaves the feeder."""
    h = plan.brick.height
    over_course = platform_z(robot, settings, layer * plan.course_height + 2 * h + settings.clearance)
    return max(over_course, platform_z(robot, settings, settings.feeder_height + h) + settings.clearance)


def default_supply(plan: BuildingPlan, courses: list[Course]) -> np.ndarray:
    """Beside the house on +x: four brick lengths past its easternmost brick, at the house's mid y."""
    corners = np.vstack([b.footprint() for c in courses for b in c.bricks])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return np.array([hi[0] + 2 * plan.brick.length, (lo[1] + hi[1]) / 2])


def check_reachable(robot: CableRobot, plan: BuildingPlan, settings: BuildSettings, supply: np.ndarray) -> None:
    """Raises PlanError naming the wall and point the robot cannot place a brick at (or the supply).

    Checks, for every layer, the placing pose over each wall point and over
    samples every half brick between points, and the travel pose above (and
    the picking and travel poses over the supply): the
    platform inside the frame, cable lengths within limits, and tensions in
    [f_min, f_max] holding it and a brick against gravity.
    """

    ch, h = plan.course_height, plan.brick.height
    z_pick = platform_z(robot, settings, settings.feeder_height + h)
    z_travel = travel_z(robot, plan, settings, plan.layers - 1)
    heights = [platform_z(robot, settings, layer * ch + h) for layer in range(plan.layers)] + [z_travel]

    def reachable(xy: np.ndarray) -> tuple[bool, float]:
        poses = np.array([[xy[0], xy[1], z, 0.0, 0.0, 0.0] for z in heights])
        margin, _ = capacity_margin(robot, poses, payload_mass=plan.brick.mass)
        lengths = inverse_kinematics(robot, poses)
        ok = (margin >= 0) & pose_inside_frame(robot, poses)
        ok &= np.all((lengths >= robot.length_min) & (lengths <= robot.length_max), axis=1)
        return bool(ok.all()), float(heights[int(np.argmin(ok))])

    for wi, wall in enumerate(plan.walls):
        name = f"wall {wi} ('{wall.name}')" if wall.name != f"wall {wi}" else f"wall {wi}"
        for k, p in enumerate(wall.points):
            ok, z = reachable(p)
            if not ok:
                raise PlanError(
                    f"{name} point {k} ({p[0]:.4f}, {p[1]:.4f}) m is outside the robot '{robot.name}''s "
                    f"reachable workspace (placing a brick there needs the platform at z = {z:.4f} m)"
                )
        for seg in (s for s in plan.segments if s.wall == wi):
            count = int(np.ceil(seg.length / (plan.brick.length / 2)))
            for s in np.linspace(0, seg.length, count + 1)[1:-1]:
                p = seg.p0 + s * seg.direction
                ok, z = reachable(p)
                if not ok:
                    k1 = (seg.index + 1) % len(wall.points)
                    raise PlanError(
                        f"{name} between points {seg.index} and {k1}, at ({p[0]:.4f}, {p[1]:.4f}) m, is outside "
                        f"the robot '{robot.name}''s reachable workspace (platform at z = {z:.4f} m)"
                    )
    heights[:] = [z_pick, z_travel]
    ok, z = reachable(supply)
    if not ok:
        raise PlanError(
            f"supply ({supply[0]:.4f}, {supply[1]:.4f}) m is outside the robot '{robot.name}''s reachable "
            f"workspace (platform at z = {z:.4f} m); set the plan's supply: [x, y]"
        )


def _check_supply_clear(plan: BuildingPlan, courses: list[Course], supply: np.ndarray) -> None:
    reach = np.hypot(plan.brick.length, plan.brick.width) / 2
    for c in courses:
        for b in c.bricks:
            if np.linalg.norm(b.center[:2] - supply) < reach + np.hypot(b.length, b.width) / 2:
                raise PlanError(
                    f"supply ({supply[0]:.4f}, {supply[1]:.4f}) m: too close to a brick of wall {b.wall} "
                    "(the feeder must stand clear of the walls)"
                )


TIMINGS = ("optimal", "hand")


class _Planner:
    """Appends stop-to-stop moves, keeping time and pose; with ``robot`` given, each move is timed
    optimally (the knots of its timed line kept for the trajectory), else by hand."""

    def __init__(self, pose: np.ndarray, settings: BuildSettings, robot: CableRobot | None = None,
                 plan: BuildingPlan | None = None, p_PoBo_P: np.ndarray | None = None) -> None:  # fmt: skip
        self.t, self.pose, self.s = 0.0, pose.copy(), settings
        self.moves: list[Move] = []
        self.robot, self.plan, self.p_PoBo_P = robot, plan, p_PoBo_P
        self.knots: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [(np.zeros(1), pose[:, None], np.zeros((6, 1)))]
        self._timings: dict[tuple, Timing] = {}
        if robot is not None:
            assert settings.winch_speed is not None and settings.winch_acceleration is not None
            self.limits = TimingLimits(settings.winch_speed, settings.winch_acceleration, settings.tension_margin)

    def _timed(self, pose: np.ndarray, cap: float | None, mass: float, smoothing: float) -> Timing:
        key = (*np.round(self.pose[:3], 9), *np.round(pose[:3], 9), cap, mass, smoothing)
        timing = self._timings.get(key)
        if timing is None:
            assert self.robot is not None
            limits = self.limits.replace(path_speed=cap)
            timing = time_optimal(
                self.robot,
                (self.pose, pose),
                limits,
                payload_mass=mass,
                p_PoPayload_P=self.p_PoBo_P,
                smoothing=smoothing,
            )
            self._timings[key] = timing
        return timing

    def go(self, kind: str, xyz, speed: float | None = None, brick=None, carrying=False, run=None) -> Move:
        pose = np.r_[np.asarray(xyz, float), self.pose[3:]]
        d = float(np.linalg.norm(pose[:3] - self.pose[:3]))
        if self.robot is None:
            T = hand_duration(d, speed or self.s.speed, self.s.acceleration, self.s.min_move_time)
        elif d < 1e-9:  # nowhere to go (the first return starts above the supply): a pause, as by hand
            T = self.s.min_move_time
            self.knots.append((np.array([self.t + T]), pose[:, None], np.zeros((6, 1))))
        else:
            assert self.plan is not None
            mass = self.plan.brick.mass * brick.length / self.plan.brick.length if carrying else 0.0
            try:
                timing = self._timed(pose, speed, mass, self.s.timing_smoothing)
            except TrajectoryError as e:
                move = Move(kind, self.t, self.t, self.pose.copy(), pose, brick, carrying, run)
                raise PlanError(f"{move.label}: timing the move: {e}") from None
            T = timing.duration
            t, values, rates = timing.samples(self.t)
            self.knots.append((t[1:], values[:, 1:], rates[:, 1:]))
        move = Move(kind, self.t, self.t + T, self.pose.copy(), pose, brick, carrying, run)
        self.moves.append(move)
        self.t, self.pose = move.t1, pose
        return move

    def wait(self, kind: str, seconds: float, brick=None, carrying=False) -> Move:
        move = Move(kind, self.t, self.t + seconds, self.pose.copy(), self.pose.copy(), brick, carrying)
        self.moves.append(move)
        self.t = move.t1
        self.knots.append((np.array([self.t]), self.pose[:, None], np.zeros((6, 1))))
        return move

    def trajectory(self) -> PiecewisePolynomial:
        """The whole build's pose trajectory: the timed lines' knots, or quintic lines (hand timing)."""
        if self.robot is None:
            poses = np.array([self.moves[0].pose0] + [m.pose1 for m in self.moves])
            times = np.array([self.moves[0].t0] + [m.t1 for m in self.moves])
            return stop_and_go_path(poses, times)
        t = np.concatenate([k[0] for k in self.knots])
        values = np.hstack([k[1] for k in self.knots])
        rates = np.hstack([k[2] for k in self.knots])
        return with_space(PiecewisePolynomial.CubicHermite(t, values, rates), "task")


def plan_build(
    robot: CableRobot,
    plan: BuildingPlan,
    settings: BuildSettings | None = None,
    layers: int | None = None,
    timing: str | None = None,
) -> BuildSequence:
    """Lays out the plan's courses and plans every move of the build (see the module docstring).

    ``timing``: "optimal" or "hand"; None: optimal where the settings give the winches' limits
    (both shipped settings do), by hand otherwise.
    """
    if layers is not None:
        plan = plan.with_layers(int(layers))
    settings = settings or settings_for(plan)
    limited = settings.winch_speed is not None and settings.winch_acceleration is not None
    timing = timing or ("optimal" if limited else "hand")
    if timing not in TIMINGS:
        raise PlanError(f"timing: expected optimal or hand, got {timing!r}")
    if timing == "optimal" and not limited:
        raise PlanError("timing optimal: the build settings give no winch_speed and winch_acceleration to time to")
    courses = lay_bricks(plan)
    supply = default_supply(plan, courses) if plan.supply is None else np.asarray(plan.supply, float)
    _check_supply_clear(plan, courses, supply)
    check_reachable(robot, plan, settings, supply)
    h, j = plan.brick.height, plan.mortar_joint
    z_pick = platform_z(robot, settings, settings.feeder_height + h)  # jaws on a brick on the feeder table
    p_PoBo_P = np.array([0.0, 0.0, robot.platform_box[0][2] - settings.tool_length - h / 2])

    start = np.r_[supply, travel_z(robot, plan, settings, 0), 0.0, 0.0, 0.0]
    p = _Planner(start, settings, *((robot, plan, p_PoBo_P) if timing == "optimal" else ()))
    picks, releases, beads, bricks = [], [], [], []
    for course in courses:
        z_travel = travel_z(robot, plan, settings, course.layer)
        above_supply = np.r_[supply, z_travel]
        if course.layer > 0:  # the mortar bed on the course below
            below = courses[course.layer - 1]
            z_nozzle = platform_z(robot, settings, below.z_bottom + h + j)
            for run in below.runs:
                p.go("bead_travel", np.r_[run.p_start, z_travel], run=run)
                p.go("bead_descend", np.r_[run.p_start, z_nozzle], run=run)
                t_start = p.t
                p.go("bead", np.r_[run.p_end, z_nozzle], settings.bead_speed, run=run)
                beads.append(Bead(run, below.layer, t_start, p.t, below.z_bottom + h, j))
                p.go("bead_lift", np.r_[run.p_end, z_travel], run=run)
        for brick in course.bricks:
            p.go("return", above_supply)
            p.go("descend_pick", np.r_[supply, z_pick + settings.approach_height], None, brick)
            p.go("approach_pick", np.r_[supply, z_pick], settings.approach_speed, brick)
            p.wait("grip", settings.grip_time, brick)
            picks.append(p.t)
            p.go("lift", np.r_[supply, z_travel], None, brick, True)
            z_place = platform_z(robot, settings, brick.top)
            p.go("travel", np.r_[brick.center[:2], z_travel], None, brick, True)
            p.go("descend", np.r_[brick.center[:2], z_place + settings.approach_height], None, brick, True)
            p.go("approach", np.r_[brick.center[:2], z_place], settings.approach_speed, brick, True)
            p.wait("settle", settings.settle_time, brick, True)
            releases.append(p.t)
            p.wait("release", settings.release_time, brick)
            p.go("retreat", np.r_[brick.center[:2], z_travel], None, brick)
            bricks.append(brick)
    p.go("return", np.r_[supply, start[2]])
    p.wait("hold", 0.5)
    masses = np.array([plan.brick.mass * b.length / plan.brick.length for b in bricks])  # cut bricks weigh less
    payload = PayloadSchedule(np.array(picks), np.array(releases), masses, np.tile(p_PoBo_P, (len(picks), 1)))
    return BuildSequence(
        plan,
        settings,
        courses,
        bricks,
        p.moves,
        p.trajectory(),
        payload,
        np.array(picks),
        np.array(releases),
        beads,
        supply,
        p_PoBo_P,
    )
