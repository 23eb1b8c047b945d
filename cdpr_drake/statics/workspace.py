"""Workspaces on a grid of positions: wrench-feasible, wrench-closure, cable
length limits and interference, for a fixed orientation or an orientation set.

A grid point is in the workspace when the criteria hold for every orientation
of the set (the total-orientation workspace). The grid is cell-centred, so
``volume`` = (points in the workspace) x (cell volume) converges as the grid refines.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import WorkspaceError
from cdpr_drake.kinematics.loop_closure import inverse_kinematics, jacobian
from cdpr_drake.kinematics.pose import as_pose_array, rotation_matrices
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.model.winch_sizing import rope_diameter
from cdpr_drake.statics import _workspace_kernels as WK
from cdpr_drake.statics.tensions import gravity_wrench

CRITERIA = ("wrench_feasible", "wrench_closure", "cable_lengths", "interference", "inside_frame")


@dataclass(frozen=True)
class WorkspaceResult:
    """The workspace on a grid.

    Attributes:
        axes: the grid coordinates (xs, ys, zs) of the cell centres in W (m).
        orientations: (K, 3) the roll-pitch-yaw set (rad).
        mask: (nx, ny, nz) points where every requested criterion holds for every orientation.
        criteria: per criterion, its (nx, ny, nz) mask.
        capacity_margin: (nx, ny, nz) least capacity margin over the orientations
            (N, mixed with N m for torques); > 0 inside the wrench-feasible workspace.
        condition_number: (nx, ny, nz) largest condition number of J over the orientations.
        min_cable_distance: (nx, ny, nz) least distance between two cables (m).
        volume: workspace volume (m^3).
        seconds: wall time of the computation.
    """

    axes: tuple[np.ndarray, np.ndarray, np.ndarray]
    orientations: np.ndarray
    mask: np.ndarray
    criteria: dict[str, np.ndarray]
    capacity_margin: np.ndarray
    condition_number: np.ndarray
    min_cable_distance: np.ndarray
    volume: float
    seconds: float
    settings: dict = field(default_factory=dict)

    @property
    def cell_volume(self) -> float:
        return float(np.prod([a[1] - a[0] if a.size > 1 else 1.0 for a in self.axes]))

    @property
    def points(self) -> np.ndarray:
        """(nx * ny * nz, 3) the grid points, in mask order."""
        X, Y, Z = np.meshgrid(*self.axes, indexing="ij")
        return np.c_[X.ravel(), Y.ravel(), Z.ravel()]

    def summary(self) -> dict:
        """A JSON-ready summary."""
        cm = self.capacity_margin[self.mask]
        cn = self.condition_number[self.mask]
        return {
            "volume_m3": self.volume,
            "grid": [int(a.size) for a in self.axes],
            "bounds_m": [[float(a[0]), float(a[-1])] for a in self.axes],
            "cell_volume_m3": self.cell_volume,
            "orientations_deg": np.rad2deg(self.orientations).tolist(),
            "points_in_workspace": int(self.mask.sum()),
            "fraction_per_criterion": {k: float(v.mean()) for k, v in self.criteria.items()},
            "capacity_margin_median": float(np.median(cm)) if cm.size else None,
            "condition_number_median": float(np.median(cn)) if cn.size else None,
            "condition_number_max": float(cn.max()) if cn.size else None,
            "seconds": self.seconds,
            **self.settings,
        }


def _combos(n: int) -> np.ndarray:
    return np.array(list(itertools.combinations(range(n), 5)), dtype=np.int64)


def _cable_pairs(robot: CableRobot) -> np.ndarray:
    U, S = robot.frame_anchors, robot.platform_anchors
    pairs = [
        (i, j)
        for i, j in itertools.combinations(range(robot.n_cables), 2)
        if np.linalg.norm(U[i] - U[j]) > 1e-9 and np.linalg.norm(S[i] - S[j]) > 1e-9
    ]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def wrench_box(force: float | np.ndarray = 0.0, torque: float | np.ndarray = 0.0) -> np.ndarray:
    """Half-widths (6,) of a box of external wrenches +-force (N) and +-torque (N m)."""
    return np.r_[np.broadcast_to(np.asarray(force, float), 3), np.broadcast_to(np.asarray(torque, float), 3)]


def capacity_margin(
    robot: CableRobot,
    poses: np.ndarray,
    wrench_half_widths: np.ndarray | None = None,
    payload_mass: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Capacity margin and wrench closure at each pose (N, 6) -> ((N,), (N,) bool).

    The cables must hold gravity (platform and payload) plus every wrench of
    the box ``wrench_half_widths`` (6,) (default: gravity alone). The margin is
    exact (hyperplane shifting), > 0 strictly inside the wrench-feasible set, and -inf where the cables
    span no wrench at all (closure False: every cable parallel, a platform kilometres from its frame).
    """
    poses = np.ascontiguousarray(np.atleast_2d(as_pose_array(poses, "poses")))
    rbox = (
        np.zeros(6)
        if wrench_half_widths is None
        else input_checks.array(wrench_half_widths, "wrench_half_widths", WorkspaceError, (6,), 0.0, 1e9)
    )
    payload_mass = input_checks.number(payload_mass, "payload_mass", WorkspaceError, 0.0, 1e6, "kg")
    wc = -np.atleast_2d(gravity_wrench(robot, poses, payload_mass))
    margin = np.empty(poses.shape[0])
    closure = np.empty(poses.shape[0], dtype=np.bool_)
    WK.capacity_margins(
        robot.frame_anchors,
        robot.platform_anchors,
        robot.pulley_radii,
        robot.pulley_axes,
        poses,
        robot.f_min,
        robot.f_max,
        np.ascontiguousarray(wc),
        rbox,
        _combos(robot.n_cables),
        margin,
        closure,
    )
    return margin, closure


def pose_inside_frame(robot: CableRobot, poses: np.ndarray) -> np.ndarray:
    """True where every corner of the platform box lies inside the frame box, per pose (N, 6)."""

    lo, hi = robot.platform_box
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    p = poses[:, None, :3] + np.einsum("nij,kj->nki", rotation_matrices(poses[:, 3:]), corners)
    return np.all((p >= robot.frame_box[0]) & (p <= robot.frame_box[1]), axis=(1, 2))


def clear_of_pulleys(robot: CableRobot, poses: np.ndarray) -> np.ndarray:
    """True where every platform anchor B_i lies at least one pulley radius outside its pulley, per pose (N, 6).

    Inside (or touching) the pulley's circle the cable has no tangent point and
    its length is not a smooth function of the pose: such a pose is not one the
    cable can reach. Point anchors (radius 0) always pass.
    """

    poses = np.atleast_2d(poses)
    r = robot.pulley_radii
    if not np.any(r > 0):
        return np.ones(poses.shape[0], dtype=bool)
    k = robot.pulley_axes
    B = poses[:, None, :3] + np.einsum("nij,kj->nki", rotation_matrices(poses[:, 3:]), robot.platform_anchors)
    v = B - robot.frame_anchors  # (N, n, 3) from the cable's entry point U_i
    along = np.einsum("nki,ki->nk", v, k)
    radial = np.linalg.norm(v - along[..., None] * k, axis=2)
    # distance from B to the pulley's centre, in the pulley's plane through B
    d = np.hypot(radial - r, along)
    return np.all((r <= 0) | (d >= 2 * r), axis=1)


def compute_workspace(
    robot: CableRobot,
    resolution: int | tuple[int, int, int] = 30,
    bounds: np.ndarray | None = None,
    orientations: np.ndarray | None = None,
    wrench_half_widths: np.ndarray | None = None,
    criteria: tuple[str, ...] = ("wrench_feasible", "cable_lengths", "interference", "inside_frame"),
    cable_diameter: float | None = None,
    payload_mass: float = 0.0,
    progress: Callable[[float], None] | None = None,
) -> WorkspaceResult:
    """The workspace of ``robot`` on a cell-centred grid.

    Args:
        resolution: cells per axis, one number or (nx, ny, nz).
        bounds: (2, 3) lower and upper corner of the grid in W; default the frame box.
        orientations: (K, 3) roll-pitch-yaw set (rad); default the home orientation.
        wrench_half_widths: (6,) a box of external wrenches on top of gravity (see :func:`wrench_box`).
        criteria: which of :data:`CRITERIA` make up ``mask``.
        cable_diameter: cables closer than this interfere (m); None: the thickest of the robot's ropes as
            sized for its f_max (:func:`cdpr_drake.model.winch_sizing.rope_diameter`: 0.5 mm on the seed,
            3.6 mm on the building robot).
        payload_mass: extra mass carried by the platform (kg).
        progress: called with the fraction done (0..1) as the grid is worked through.
    """
    if cable_diameter is None:
        cable_diameter = float(np.max(rope_diameter(robot.f_max)))
    unknown = set(criteria) - set(CRITERIA)
    if unknown:
        raise WorkspaceError(f"criteria: unknown {sorted(unknown)}; choose from {', '.join(CRITERIA)}")
    res = np.broadcast_to(np.asarray(resolution, dtype=int), 3)
    if np.any(res < 1):
        raise WorkspaceError(f"resolution: need at least 1 cell per axis, got {resolution}")
    box = robot.frame_box if bounds is None else np.asarray(bounds, float)
    if box.shape != (2, 3) or np.any(box[0] >= box[1]) or not np.all(np.isfinite(box)):
        raise WorkspaceError("bounds: expected [[xmin, ymin, zmin], [xmax, ymax, zmax]] with min < max")
    rpy = np.atleast_2d(robot.home_pose[3:] if orientations is None else np.asarray(orientations, float))
    if rpy.shape[1] != 3 or not np.all(np.isfinite(rpy)):
        raise WorkspaceError("orientations: expected (K, 3) finite roll-pitch-yaw angles")

    t0 = time.perf_counter()
    axes = tuple((box[0, a] + (np.arange(res[a]) + 0.5) * (box[1, a] - box[0, a]) / res[a]) for a in range(3))
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    p = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    P, K = p.shape[0], rpy.shape[0]
    poses = np.ascontiguousarray(np.c_[np.repeat(p, K, axis=0), np.tile(rpy, (P, 1))])

    out: dict[str, np.ndarray] = {}
    margin = np.empty(poses.shape[0])
    closure = np.empty(poses.shape[0], dtype=bool)
    # In slices of at most 50,000 poses: a signal is handled between two compiled calls.
    chunks = np.array_split(np.arange(poses.shape[0]), max(20 if progress else 1, -(-poses.shape[0] // 50_000)))
    for done, idx in enumerate(chunks):
        margin[idx], closure[idx] = capacity_margin(robot, poses[idx], wrench_half_widths, payload_mass)
        if progress:
            progress(0.9 * (done + 1) / len(chunks))
    out["wrench_feasible"] = margin >= 0
    out["wrench_closure"] = closure
    lengths = inverse_kinematics(robot, poses)
    out["cable_lengths"] = np.all((lengths >= robot.length_min) & (lengths <= robot.length_max), axis=1)
    dist = np.empty(poses.shape[0])
    hit = np.empty(poses.shape[0], dtype=np.bool_)
    WK.interference(
        robot.frame_anchors,
        robot.platform_anchors,
        robot.pulley_radii,
        robot.pulley_axes,
        poses,
        robot.platform_box[0],
        robot.platform_box[1],
        _cable_pairs(robot),
        dist,
        hit,
    )
    out["interference"] = (dist >= cable_diameter) & ~hit
    out["inside_frame"] = pose_inside_frame(robot, poses)
    shape = tuple(int(v) for v in res)

    def per_point(values: np.ndarray, reduce) -> np.ndarray:
        return reduce(values.reshape(P, K), axis=1).reshape(shape)

    masks = {name: per_point(v, np.all) for name, v in out.items()}
    mask = np.logical_and.reduce([masks[c] for c in criteria]) if criteria else np.ones(shape, bool)
    # Conditioning only where it matters (inside the mask), batched.
    cond = np.full(P * K, np.nan)
    inside = np.repeat(mask.ravel(), K)
    if inside.any():
        J = jacobian(robot, poses[inside])
        s = np.sqrt(np.maximum(np.linalg.eigvalsh(np.swapaxes(J, 1, 2) @ J), 0.0))
        cond[inside] = s[:, -1] / np.maximum(s[:, 0], 1e-300)
    seconds = time.perf_counter() - t0
    cell = float(np.prod((box[1] - box[0]) / res))
    return WorkspaceResult(
        axes=axes,
        orientations=rpy,
        mask=mask,
        criteria=masks,
        capacity_margin=per_point(margin, np.min),
        condition_number=per_point(cond, np.max),
        min_cable_distance=per_point(dist, np.min),
        volume=float(mask.sum() * cell),
        seconds=seconds,
        settings={
            "criteria": list(criteria),
            "cable_diameter_m": cable_diameter,
            "payload_mass_kg": payload_mass,
            "wrench_half_widths": None if wrench_half_widths is None else list(map(float, wrench_half_widths)),
        },
    )


def sample_poses(
    robot: CableRobot,
    count: int,
    rng: np.random.Generator,
    max_angle: float = np.deg2rad(15),
    margin: float = 0.0,
) -> np.ndarray:
    """``count`` random poses (count, 6) in the wrench-feasible workspace, inside the frame.

    Positions are uniform in the frame box and angles uniform in
    [-max_angle, max_angle]; a pose is kept when the cables hold the platform
    against gravity with capacity margin > ``margin``, its lengths are in limits
    and every platform anchor is clear of its pulley (:func:`clear_of_pulleys`).
    """
    # Draw positions from the bounding box of the home-orientation workspace (a coarse grid).
    coarse = compute_workspace(robot, 16, criteria=("wrench_feasible", "inside_frame"))
    inside = coarse.points[coarse.mask.ravel()]
    if inside.size == 0:
        raise WorkspaceError(f"sample_poses: robot '{robot.name}' has no wrench-feasible pose at home orientation")
    half_cell = np.array([(a[1] - a[0]) if a.size > 1 else 0.0 for a in coarse.axes])
    lo = np.maximum(inside.min(axis=0) - half_cell, robot.frame_box[0])
    hi = np.minimum(inside.max(axis=0) + half_cell, robot.frame_box[1])
    kept: list[np.ndarray] = []
    total = 0
    for _ in range(200):
        trial = np.c_[rng.uniform(lo, hi, (4 * count, 3)), rng.uniform(-max_angle, max_angle, (4 * count, 3))]
        trial += np.r_[np.zeros(3), robot.home_pose[3:]]
        m, _ = capacity_margin(robot, trial)
        ok = (m > margin) & pose_inside_frame(robot, trial) & clear_of_pulleys(robot, trial)
        lengths = inverse_kinematics(robot, trial)
        ok &= np.all((lengths >= robot.length_min) & (lengths <= robot.length_max), axis=1)
        kept.append(trial[ok])
        total += int(ok.sum())
        if total >= count:
            return np.concatenate(kept)[:count]
    raise WorkspaceError(f"sample_poses: found only {total} of {count} feasible poses")


def cable_failure_margins(robot: CableRobot, poses: np.ndarray) -> np.ndarray:
    """Capacity margin (n, N) against gravity at each pose (N, 6) with cable i broken (removed).

    A non-negative entry means the remaining cables can still hold the platform
    statically at that pose, within their tension limits: the supervisor can
    hold it there (or lower it) after that failure.
    """
    poses = np.atleast_2d(np.asarray(poses, float))
    margins = np.empty((robot.n_cables, poses.shape[0]))
    for i in range(robot.n_cables):
        reduced = robot.subset(np.arange(robot.n_cables) != i)
        margins[i] = capacity_margin(reduced, poses)[0]
    return margins
