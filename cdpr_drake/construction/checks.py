"""Is a planned build feasible? Cable limits, tensions with the brick carried, collisions.

:func:`check_build` samples the build's trajectory and reports, each with the
brick (or mortar bead) whose move it happens in:
  * every violation :func:`cdpr_drake.planning.checks.check_trajectory`
    finds (lengths, winch speeds and torques, slack, over-tension, leaving
    the frame, predicted following error), with each brick's mass carried
    from its pick to its release;
  * a cable passing through a laid brick (along its chord, or along its catenary's curve
    with ``cable_model="catenary"``) or the carried one (along the chord: the carried brick
    hangs below the platform, within a metre of the cables' platform ends);
  * the carried brick dipping into a laid one (its clearance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr_drake.cables.sag import cable_curve, sag_columns_at
from cdpr_drake.common.errors import PlanError
from cdpr_drake.construction.layout import Brick
from cdpr_drake.construction.plan import BuildingPlan
from cdpr_drake.construction.sequence import BuildSequence, BuildSettings, plan_build
from cdpr_drake.kinematics.pose import rotation_matrices
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.checks import TrajectoryReport, check_trajectory

CURVE_SEGMENTS = 24
"""A sagging cable is tested against the bricks as this many straight pieces of its catenary."""


@dataclass(frozen=True)
class BuildCheck:
    """What :func:`check_build` found; ``problems`` are one line each, naming the brick and time."""

    ok: bool
    problems: list[str]
    report: TrajectoryReport
    cable_hits: int  # samples where a cable passes through a brick
    min_carried_clearance: float  # m, carried brick above laid bricks it is over (inf if never over one)
    min_tension: float  # N, planned (with inertia), over the build
    max_tension: float

    def summary(self) -> str:
        if self.ok:
            return (
                f"build plan OK: {self.report.times.size} samples, planned tensions "
                f"{self.min_tension:.2f}..{self.max_tension:.2f} N, carried brick clearance "
                f"{1e3 * self.min_carried_clearance:.1f} mm, no cable touches a brick"
            )
        return "build plan NOT feasible:\n  " + "\n  ".join(self.problems)


def _boxes(bricks: list[Brick]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    centres = np.array([b.center for b in bricks]).reshape(-1, 3)
    yaws = np.array([b.yaw for b in bricks])
    half = np.array([[b.length / 2, b.width / 2, b.height / 2] for b in bricks]).reshape(-1, 3)
    return centres, yaws, half


def segments_hit_boxes(
    A: np.ndarray, B: np.ndarray, centres: np.ndarray, yaws: np.ndarray, half: np.ndarray
) -> np.ndarray:
    """Slab test: does segment A[s]B[s] (S, 3) pass through box k (K boxes, yawed about z)? -> (S, K) bool."""
    c, s = np.cos(yaws), np.sin(yaws)
    rel_a, rel_b = A[:, None, :] - centres[None], B[:, None, :] - centres[None]

    def to_box(r):
        return np.stack([c * r[..., 0] + s * r[..., 1], -s * r[..., 0] + c * r[..., 1], r[..., 2]], axis=-1)

    a, d = to_box(rel_a), to_box(rel_b) - to_box(rel_a)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-half[None] - a) / d, (half[None] - a) / d
    parallel = np.abs(d) < 1e-15
    inside = np.abs(a) <= half[None]
    t_in = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    t_out = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    lo = np.maximum(t_in.max(axis=-1), 0.0)
    hi = np.minimum(t_out.min(axis=-1), 1.0)
    return lo <= hi


def segments_hit_own_box(
    A: np.ndarray, B: np.ndarray, centres: np.ndarray, yaws: np.ndarray, half: np.ndarray
) -> np.ndarray:
    """Slab test of each sample's segments A[s, i]B[s, i] (S, n, 3) against that sample's own box s
    (centres (S, 3), yaws (S,), half sizes (S, 3)) -> (S, n) bool."""
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]

    def to_box(p):
        r = p - centres[:, None, :]
        return np.stack([c * r[..., 0] + s * r[..., 1], -s * r[..., 0] + c * r[..., 1], r[..., 2]], axis=-1)

    a = to_box(A)
    d = to_box(B) - a
    h = half[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - a) / d, (h - a) / d
    parallel = np.abs(d) < 1e-15
    inside = np.abs(a) <= h
    t_in = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    t_out = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    return np.maximum(t_in.max(axis=-1), 0.0) <= np.minimum(t_out.min(axis=-1), 1.0)


def _carried_boxes(seq: BuildSequence, poses: np.ndarray, index: np.ndarray):
    """Centres (T, 3), yaws (T,) and half sizes (T, 3) of the brick held at each sample (index >= 0)."""
    R = rotation_matrices(poses[:, 3:])
    centres = poses[:, :3] + R @ seq.p_PoBo_P
    b = [seq.bricks[k] for k in index]
    yaws = np.array([x.yaw for x in b]) + poses[:, 5]
    half = np.array([[x.length / 2, x.width / 2, x.height / 2] for x in b]).reshape(-1, 3)
    return centres, yaws, half


def _footprints_overlap(c1, yaw1, h1, c2, yaw2, h2) -> np.ndarray:
    """2D separating-axis test of one rectangle against K rectangles -> (K,) True where they overlap."""

    def corners(c, yaw, h):
        u = np.stack([np.cos(yaw), np.sin(yaw)], -1)
        v = np.stack([-np.sin(yaw), np.cos(yaw)], -1)
        signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
        return (
            c[..., None, :2]
            + signs[:, :1] * h[..., None, :1] * u[..., None, :]
            + signs[:, 1:] * h[..., None, 1:2] * v[..., None, :]
        )

    P = corners(c1[None], np.atleast_1d(yaw1), h1[None])  # (1, 4, 2)
    Q = corners(c2, yaw2, h2)  # (K, 4, 2)
    overlap = np.ones(Q.shape[0], bool)
    for poly in (np.broadcast_to(P, Q.shape), Q):
        for k in range(4):
            edge = poly[:, (k + 1) % 4] - poly[:, k]
            n = np.stack([-edge[:, 1], edge[:, 0]], -1)
            pa = np.einsum("kij,kj->ki", np.broadcast_to(P, Q.shape), n)
            pb = np.einsum("kij,kj->ki", Q, n)
            scale = np.linalg.norm(n, axis=1) * 1e-7
            overlap &= ~((pa.max(1) <= pb.min(1) + scale) | (pb.max(1) <= pa.min(1) + scale))
    return overlap


def check_build(
    robot: CableRobot, seq: BuildSequence, rate_hz: float = 100.0, cable_model: str = "straight"
) -> BuildCheck:
    """Checks every move of ``seq`` (see the module docstring) at ``rate_hz`` samples.

    ``cable_model`` "catenary": the tensions on the sagging cables (sag included, both ends within the
    limits), and the cables against the bricks along their catenary curves rather than their chords.
    """
    settings = seq.settings
    report = check_trajectory(
        robot,
        seq.trajectory,
        "task",
        rate_hz=rate_hz,
        payload_mass=seq.payload,
        v_max=settings.winch_speed,
        a_max=settings.winch_acceleration,
        cable_model=cable_model,
    )
    problems = [f"{seq.move_at(v.time).label}: {v}" for v in report.violations]
    t, poses = report.times, report.poses
    carried = seq.payload.index_at(t)
    laid_count = np.searchsorted(seq.release_times, t, side="right")  # bricks released by t
    centres, yaws, half = _boxes(seq.bricks)

    # Cables against laid bricks, in chunks of samples: only the (sample, cable) pairs whose cable reaches
    # down to the highest laid brick's top are tested, each along its chord or its catenary's curve.
    R = rotation_matrices(poses[:, 3:])
    B = poses[:, None, :3] + np.einsum("tij,kj->tki", R, robot.platform_anchors)  # (T, n, 3)
    U = np.broadcast_to(robot.frame_anchors, B.shape)
    radius = settings.cable_radius
    grown = half + radius
    tops = centres[:, 2] + half[:, 2]
    top_so_far = np.maximum.accumulate(tops) if tops.size else tops
    planned = np.where(np.isfinite(report.tensions), report.tensions, robot.f_min)
    hits, first_hit = 0, None
    hit_samples: set[int] = set()
    for c0 in range(0, t.size, 2000):
        sl = slice(c0, min(c0 + 2000, t.size))
        m_laid = laid_count[sl]
        if not m_laid.max(initial=0):
            continue
        highest = np.where(m_laid > 0, top_so_far[np.maximum(m_laid - 1, 0)], -np.inf)
        low = np.minimum(U[sl, :, 2], B[sl, :, 2])
        sag = np.zeros(low.shape)
        if cable_model == "catenary":
            sag = sag_columns_at(robot, poses[sl], planned[sl]).sag
        for j, i in np.argwhere(low - sag <= highest[:, None] + radius):
            sample, m = sl.start + int(j), int(m_laid[j])
            if cable_model == "catenary":
                points = cable_curve(robot, poses[sample], i, planned[sample, i], CURVE_SEGMENTS)
            else:
                points = np.array([U[sample, i], B[sample, i]])
            hit = segments_hit_boxes(points[:-1], points[1:], centres[:m], yaws[:m], grown[:m]).any(axis=0)
            if hit.any():
                hit_samples.add(sample)
                if first_hit is None or sample < first_hit[0]:
                    first_hit = (sample, int(i), int(np.flatnonzero(hit)[0]))
    hits = len(hit_samples)
    on = np.flatnonzero(carried >= 0)
    if on.size:
        cc, cy, ch = _carried_boxes(seq, poses[on], carried[on])
        own = segments_hit_own_box(U[on], B[on], cc, cy, ch + radius)  # (S, n)
        for j in np.flatnonzero(own.any(axis=1)):
            hits += 1
            if first_hit is None or on[j] < first_hit[0]:
                first_hit = (int(on[j]), int(np.flatnonzero(own[j])[0]), -1)
    if first_hit is not None:
        s, cable, k = first_hit
        what = "the carried brick" if k < 0 else f"brick {seq.bricks[k].index} of layer {seq.bricks[k].layer + 1}"
        problems.append(
            f"{seq.move_at(t[s]).label}: t = {t[s]:.3f} s: cable {robot.cable_names[cable]} passes through {what} "
            f"({hits} samples with a cable through a brick)"
        )

    # The carried brick over laid bricks: only samples low enough to touch one, only bricks near it.
    clearance = np.inf
    if on.size:
        tops = centres[:, 2] + half[:, 2]
        reach = np.linalg.norm(half[:, :2], axis=1)
        bottoms = cc[:, 2] - ch[:, 2]
        max_top = np.array([tops[: int(m)].max() if m else -np.inf for m in laid_count[on]])
        for low in np.flatnonzero(bottoms < max_top + 0.005):
            j, at, m = int(low), int(on[low]), int(laid_count[on[low]])
            near = np.flatnonzero(
                np.linalg.norm(centres[:m, :2] - cc[j, :2], axis=1) < reach[:m] + np.linalg.norm(ch[j, :2])
            )
            if near.size == 0:
                continue
            over = near[_footprints_overlap(cc[j], cy[j], ch[j], centres[near], yaws[near], half[near])]
            if over.size:
                gap = float(bottoms[j] - tops[over].max())
                clearance = min(clearance, gap)
                if gap < -1e-6:
                    problems.append(
                        f"{seq.move_at(t[at]).label}: t = {t[at]:.3f} s: the carried brick dips "
                        f"{-1e3 * gap:.2f} mm into a laid brick"
                    )
                    break
    tensions = report.tensions[np.isfinite(report.tensions).all(axis=1)]
    return BuildCheck(
        not problems,
        problems,
        report,
        hits,
        float(clearance),
        float(tensions.min()) if tensions.size else float("nan"),
        float(tensions.max()) if tensions.size else float("nan"),
    )


def plan_and_check(
    robot: CableRobot,
    plan: BuildingPlan,
    layers: int | None = None,
    settings: BuildSettings | None = None,
    cable_model: str = "straight",
) -> tuple[BuildSequence, BuildCheck]:
    """The build sequence and its check (tensions and clearances with ``cable_model``'s cables); raises
    PlanError listing the infeasible moves with their bricks."""
    sequence = plan_build(robot, plan, settings, layers)
    check = check_build(robot, sequence, sequence.settings.check_rate_hz, cable_model)
    if not check.ok:
        count = len(check.problems)
        more = f" (and {count - 3} more)" if count > 3 else ""
        raise PlanError(
            f"the build of '{plan.name}' is not feasible for robot '{robot.name}': {count} problem(s): "
            + "; ".join(check.problems[:3])
            + more
        )
    return sequence, check
