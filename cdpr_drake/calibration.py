"""Calibration of the kinematic parameters: laser-to-plane (paper eq. 4) and self-calibration.

Model. A laser is a ray fixed in P: origin o_P and unit direction d_P. It reads
the distance along the ray to the plane {x : nu . x = c} (W):

    s = (c - nu . (p_WPo + R_WP o_P)) / (nu . R_WP d_P).

One calibration pose j: the commanded lengths L_j (from the nominal model's
IK of a chosen pose); the robot reaches the pose x_j of the *true* robot with
lengths L_j + delta (delta: encoder zero offsets), the least-squares FK pose,
which each evaluation of the model recomputes (paper eq. 3 inside eq. 4).

Identification minimises the readings' residuals (the paper forms
phi = d_exp^2 - d_mes^2; the plain difference is used here, it has the same
zero and is better scaled) over the chosen parameters with scipy's
least_squares and an analytic Jacobian: d x_j / d theta follows from the FK's
stationarity J^T (l - L) = 0, i.e. dx = -(J^T J)^-1 J^T d(l - L)/d theta.

Gauge. Plane readings do not change when the whole frame slides in x, y or
turns about the plane's normal (3 directions); cable lengths alone do not see
any rigid motion of the frame (6). These directions are found in the SVD of
the identification Jacobian and fixed by convention: the mean displacement of
the frame anchors, and their mean rotation about the frame centroid, are zero
in the unobservable directions (weighted constraint rows).

Point anchors only (pulley radii are ignored by calibration).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from cdpr_drake import _kernels as K
from cdpr_drake.errors import CdprError
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.pose import rotation_matrices
from cdpr_drake.robot import CableRobot

PARAMETERS = ("frame_anchors", "platform_anchors", "length_offsets", "laser_mounting")
Laser = tuple[np.ndarray, np.ndarray]
Plane = tuple[np.ndarray, float]
BASE_PLANE: Plane = (np.array([0.0, 0.0, 1.0]), 0.0)
# least_squares settings of both identifications: trust region, Jacobian scaling, run to convergence.
_SOLVER = dict(method="trf", x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15)


class CalibrationError(CdprError, ValueError):
    """Calibration data or settings are invalid."""


# ------------------------------------------------------------------ the model
def _check_lasers(lasers: Sequence[Laser]) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for i, laser in enumerate(lasers):
        try:
            o, d = (np.asarray(v, float) for v in laser)
        except (TypeError, ValueError):
            raise CalibrationError(f"laser {i}: expected (origin_P, direction_P), two 3-vectors") from None
        if o.shape != (3,) or d.shape != (3,) or not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
            raise CalibrationError(f"laser {i}: origin and direction must be finite 3-vectors")
        if np.linalg.norm(d) < 1e-12:
            raise CalibrationError(f"laser {i}: direction has zero length")
        out.append((o, d / np.linalg.norm(d)))
    if not out:
        raise CalibrationError("lasers: need at least one laser")
    return out


def _check_plane(plane: Plane) -> tuple[np.ndarray, float]:
    nu = np.asarray(plane[0], float)
    if nu.shape != (3,) or np.linalg.norm(nu) < 1e-12 or not np.isfinite(plane[1]):
        raise CalibrationError("plane: expected (normal_W, offset) with a non-zero normal")
    return nu / np.linalg.norm(nu), float(plane[1])


def _fk_poses(robot: CableRobot, lengths: np.ndarray, guesses: np.ndarray | None) -> np.ndarray:
    """Least-squares FK of each row (warm-started from guesses when given)."""
    from cdpr_drake.kinematics import forward_kinematics

    result = (
        forward_kinematics(robot, lengths, initial_guess=guesses)
        if guesses is not None
        else (forward_kinematics(robot, lengths))
    )
    return result.pose


def laser_readings(poses: np.ndarray, lasers: Sequence[Laser], plane: Plane) -> np.ndarray:
    """Distances (M, k) along each laser ray to the plane, at poses (M, 6)."""
    nu, c = _check_plane(plane)
    R = rotation_matrices(np.atleast_2d(poses)[:, 3:])
    p = np.atleast_2d(poses)[:, :3]
    out = np.empty((p.shape[0], len(lasers)))
    for k, (o, d) in enumerate(_check_lasers(lasers)):
        origin = p + R @ o
        direction = R @ d
        denom = direction @ nu
        if np.any(np.abs(denom) < 1e-9):
            raise CalibrationError(f"laser {k}: parallel to the plane at some pose; it never hits it")
        out[:, k] = (c - origin @ nu) / denom
    return out


def simulate_laser_measurements(
    true_robot: CableRobot,
    lengths: np.ndarray,
    lasers: Sequence[Laser],
    plane: Plane = BASE_PLANE,
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
    length_offsets: np.ndarray | None = None,
    fixed_orientation: bool = False,
    commanded_poses: np.ndarray | None = None,
) -> np.ndarray:
    """Laser readings (M, k) of the true robot commanded with ``lengths`` (M, n), plus Gaussian noise (m).

    The true pose is the least-squares FK pose of the true robot. With large
    model errors the lengths are millimetres inconsistent and that problem has
    several minima; ``commanded_poses`` (M, 6) picks the one the robot reaches
    continuously from where it was sent (FK warm-started there), as the
    calibration model does. ``fixed_orientation``: a 3-DoF Cartesian mechanism.
    """
    lengths = _check_lengths(true_robot, lengths)
    actual = lengths + (0.0 if length_offsets is None else np.asarray(length_offsets, float))
    if fixed_orientation:
        problem = _LaserProblem.__new__(_LaserProblem)
        problem.L = actual
        poses = problem._fk_position_only(
            true_robot.frame_anchors,
            true_robot.platform_anchors,
            np.zeros(true_robot.n_cables),
            np.tile(true_robot.home_pose, (len(actual), 1)),
        )
    else:
        poses = _fk_poses(true_robot, actual, None if commanded_poses is None else np.asarray(commanded_poses, float))
    readings = laser_readings(poses, lasers, plane)
    if noise_std > 0:
        rng = rng or np.random.default_rng()
        readings = readings + rng.normal(0.0, noise_std, readings.shape)
    return readings


def _check_lengths(robot: CableRobot, lengths) -> np.ndarray:
    L = np.asarray(lengths, float)
    if L.ndim != 2 or L.shape[1] != robot.n_cables:
        raise CalibrationError(f"lengths: expected shape (M, {robot.n_cables}), got {L.shape}")
    if not np.all(np.isfinite(L)):
        raise CalibrationError("lengths: contains a non-finite number")
    return L


# -------------------------------------------------------------- parameters
@dataclass(frozen=True)
class _Layout:
    """Where each parameter block sits in the parameter vector theta."""

    blocks: tuple[str, ...]
    n: int
    k: int

    def size(self, block: str) -> int:
        return {
            "frame_anchors": 3 * self.n,
            "platform_anchors": 3 * self.n,
            "length_offsets": self.n,
            "laser_mounting": 6 * self.k,
        }[block]

    def slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for b in self.blocks:
            out[b] = slice(start, start + self.size(b))
            start += self.size(b)
        return out

    @property
    def total(self) -> int:
        return sum(self.size(b) for b in self.blocks)

    def names(self, robot: CableRobot) -> list[str]:
        names = []
        for b in self.blocks:
            if b in ("frame_anchors", "platform_anchors"):
                names += [f"{b[0]}_{c}.{a}" for c in robot.cable_names for a in "xyz"]
            elif b == "length_offsets":
                names += [f"offset_{c}" for c in robot.cable_names]
            else:
                names += [f"laser{i}.{q}" for i in range(self.k) for q in ("ox", "oy", "oz", "dx", "dy", "dz")]
        return names


def _unpack(theta, layout: _Layout, robot: CableRobot, lasers):
    sl = layout.slices()
    U = robot.frame_anchors + (theta[sl["frame_anchors"]].reshape(-1, 3) if "frame_anchors" in sl else 0.0)
    S = robot.platform_anchors + (theta[sl["platform_anchors"]].reshape(-1, 3) if "platform_anchors" in sl else 0.0)
    delta = theta[sl["length_offsets"]] if "length_offsets" in sl else np.zeros(robot.n_cables)
    if "laser_mounting" in sl:
        m = theta[sl["laser_mounting"]].reshape(-1, 6)
        lasers = [(o + m[i, :3], d + m[i, 3:]) for i, (o, d) in enumerate(lasers)]
    return np.ascontiguousarray(U), np.ascontiguousarray(S), delta, lasers


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x, the cross-product matrix: [v]x a = v x a."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _gauge_rows(layout: _Layout, robot: CableRobot, dims: str) -> np.ndarray:
    """Convention rows fixing the frame's unobservable rigid motion (``dims``: "planar" or "spatial")."""
    if "frame_anchors" not in layout.blocks:
        return np.zeros((0, layout.total))
    sl = layout.slices()["frame_anchors"]
    U = robot.frame_anchors
    c = U.mean(axis=0)
    rows = []
    axes_t = (0, 1) if dims == "planar" else (0, 1, 2)
    axes_r = (2,) if dims == "planar" else (0, 1, 2)
    for a in axes_t:
        r = np.zeros(layout.total)
        r[sl][a::3] = 1.0 / robot.n_cables
        rows.append(r)
    for a in axes_r:
        e = np.zeros(3)
        e[a] = 1.0
        r = np.zeros(layout.total)
        # the rotation about axis a through c moves U_i by e x (U_i - c): project dU on it
        r[sl] = np.cross(e, U - c).ravel() / max(np.sum(np.cross(e, U - c) ** 2), 1e-300)
        rows.append(r)
    return np.array(rows)


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class Identifiability:
    """What the chosen poses and measurements can identify.

    Attributes:
        parameters: the number of parameters.
        rank: the numerical rank of the identification Jacobian.
        unobservable: parameters - rank, the unobservable directions (the gauge among them).
        gauge: how many of those the convention fixes.
        condition_number: s_max / s_rank over the identifiable directions.
        observability_index: (s_1 ... s_rank)^(1/rank) / sqrt(M), Borm and Menq's O1.
        singular_values: all singular values, descending.
        identifiable: rank == parameters - gauge.
    """

    parameters: int
    rank: int
    unobservable: int
    gauge: int
    condition_number: float
    observability_index: float
    singular_values: np.ndarray
    identifiable: bool

    def summary(self) -> str:
        verdict = "identifiable" if self.identifiable else "NOT identifiable"
        return (
            f"{verdict}: rank {self.rank} of {self.parameters} parameters ({self.unobservable} unobservable "
            f"directions, {self.gauge} fixed by the gauge convention); condition number "
            f"{self.condition_number:.3g}, observability index {self.observability_index:.3g}"
        )


def identifiability(J: np.ndarray, gauge: int, poses: int, rtol: float = 1e-7) -> Identifiability:
    """The identifiability report of a Jacobian J (rows: measurements, columns: parameters)."""
    s = np.linalg.svd(J, compute_uv=False)
    tol = rtol * s[0] if s.size and s[0] > 0 else 0.0
    rank = int(np.sum(s > tol))
    ident = s[:rank]
    cond = float(ident[0] / ident[-1]) if rank else float("inf")
    o1 = float(np.exp(np.mean(np.log(ident))) / np.sqrt(max(poses, 1))) if rank else 0.0
    return Identifiability(J.shape[1], rank, J.shape[1] - rank, gauge, cond, o1, s, rank >= J.shape[1] - gauge)


@dataclass(frozen=True)
class CalibrationResult:
    """The calibrated robot and how it was obtained.

    Attributes:
        robot: the calibrated CableRobot.
        estimates: {parameter name: value}; deltas from nominal for anchors and lasers, offsets in m.
        std: {parameter name: standard deviation} from the residual and (J^T J)^+.
        lasers: the (calibrated) lasers.
        length_offsets: (n,) estimated encoder offsets (m).
        residual_rms_before, residual_rms_after: RMS measurement residual (m).
        report: the identifiability of the chosen poses at the solution.
        iterations: function evaluations of the solver.
        fit_ok: the RMS residual came down to ``accept_rms`` (a larger one means
            the solver stopped in a local minimum: the result is not to be used).
    """

    robot: CableRobot
    estimates: dict[str, float]
    std: dict[str, float]
    lasers: list[Laser]
    length_offsets: np.ndarray
    residual_rms_before: float
    residual_rms_after: float
    report: Identifiability
    iterations: int
    fit_ok: bool = True
    extra: dict = field(default_factory=dict)


# ------------------------------------------------------------- identification
class _LaserProblem:
    """Residuals and Jacobian of the laser-to-plane identification."""

    def __init__(self, robot, lengths, distances, lasers, plane, layout, gauge_weight, fixed_orientation):
        self.robot, self.L, self.s_meas = robot, lengths, distances
        self.lasers, (self.nu, self.c) = lasers, plane
        self.layout = layout
        self.fixed_orientation = fixed_orientation
        self.G = gauge_weight * _gauge_rows(layout, robot, "planar")
        self.poses = _fk_poses(robot, lengths, None) if not fixed_orientation else None
        if fixed_orientation:
            self.poses = self._fk_position_only(
                robot.frame_anchors,
                robot.platform_anchors,
                np.zeros(robot.n_cables),
                np.tile(robot.home_pose, (lengths.shape[0], 1)),
            )
        self.initial_poses = self.poses.copy()

    def _fk_position_only(self, U, S, delta, guesses):
        """FK of a 3-DoF Cartesian mechanism: orientation held at zero, position by Gauss-Newton."""
        poses = guesses.copy()
        poses[:, 3:] = 0.0
        for _ in range(30):
            d = poses[:, None, :3] + S[None] - U[None]
            l = np.linalg.norm(d, axis=2)
            n = d / l[..., None]
            r = l - (self.L + delta)
            step = np.linalg.solve(np.einsum("mia,mib->mab", n, n), np.einsum("mia,mi->ma", n, r)[..., None])[..., 0]
            poses[:, :3] -= step
            if np.abs(step).max() < 1e-13:
                break
        return poses

    def evaluate(self, theta, jacobian: bool):
        U, S, delta, lasers = _unpack(theta, self.layout, self.robot, self.lasers)
        robot = self.robot
        M, n = self.L.shape
        # Each FK starts from the commanded pose (the nominal FK of the lengths), never from the
        # last evaluation: the model is a function of theta alone, on the branch the robot reaches.
        if self.fixed_orientation:
            poses = self._fk_position_only(U, S, delta, self.initial_poses)
        else:
            poses = np.empty((M, 6))
            st, it, res = np.empty(M, np.int64), np.empty(M, np.int64), np.empty(M)
            K.fk_batch(
                U,
                S,
                robot.pulley_radii * 0,
                robot.pulley_axes,
                np.ascontiguousarray(self.L + delta),
                np.ascontiguousarray(self.initial_poses),
                False,
                False,
                np.zeros(3),
                200,
                1e-12,
                poses,
                st,
                it,
                res,
            )
        self.poses = poses
        lasers_n = [(o, d / np.linalg.norm(d)) for o, d in lasers]
        s = laser_readings(poses, lasers_n, (self.nu, self.c))
        r = np.r_[(s - self.s_meas).ravel(), self.G @ theta]
        if not jacobian:
            return r
        return r, self._jacobian(theta, U, S, lasers, poses, s)

    def _pose_sensitivity(self, U, S, R, pose, L, sl, P):
        """d x / d theta (6, P) of the least-squares FK pose, exact also for inconsistent lengths.

        The pose solves g(x, theta) = J^T rho = 0 with rho = l(x) - L; so
        dx = -(J^T J + sum_i rho_i H_i)^-1 dg/dtheta, with H_i the second
        derivative of l_i along the twist [dp; dw]: with d = B - U,
        dd = dp - [b]x dw and Pn = I - n n^T, H_i = M^T Pn M / l + diag(0, Q),
        Q = (n b^T + b n^T) / 2 - (n . b) I.
        """
        n_c = U.shape[0]
        b = S @ R.T
        d = pose[:3] + b - U
        l = np.linalg.norm(d, axis=1)
        nv = d / l[:, None]
        rho = l - L
        I3 = np.eye(3)
        A = np.zeros((6, 6))
        dg = np.zeros((6, P))
        for i in range(n_c):
            n, bi = nv[i], b[i]
            Pn = (I3 - np.outer(n, n)) / l[i]
            Mt = np.r_[I3, _skew(bi)]  # M^T, M = [I, -[b]x]
            Ji = np.r_[n, np.cross(bi, n)]
            Q = 0.5 * (np.outer(n, bi) + np.outer(bi, n)) - (n @ bi) * I3
            H = Mt @ Pn @ Mt.T
            H[3:, 3:] += Q
            A += np.outer(Ji, Ji) + rho[i] * H
            if "frame_anchors" in sl:
                c = slice(sl["frame_anchors"].start + 3 * i, sl["frame_anchors"].start + 3 * i + 3)
                dg[:, c] += np.outer(Ji, -n) + rho[i] * (-Mt @ Pn)
            if "platform_anchors" in sl:
                c = slice(sl["platform_anchors"].start + 3 * i, sl["platform_anchors"].start + 3 * i + 3)
                dJ = Mt @ Pn @ R
                dJ[3:] += -_skew(n) @ R
                dg[:, c] += np.outer(Ji, n @ R) + rho[i] * dJ
            if "length_offsets" in sl:
                dg[:, sl["length_offsets"].start + i] += -Ji
        if self.fixed_orientation:
            dx = np.zeros((6, P))
            dx[:3] = -np.linalg.solve(A[:3, :3], dg[:3])
            return dx
        return -np.linalg.solve(A, dg)

    def _jacobian(self, theta, U, S, lasers, poses, s):
        layout, sl = self.layout, self.layout.slices()
        M, n = self.L.shape
        k = len(lasers)
        P = layout.total
        R = rotation_matrices(poses[:, 3:])
        J = np.zeros((M * k, P))
        delta = _unpack(theta, layout, self.robot, self.lasers)[2]
        for j in range(M):
            dx = self._pose_sensitivity(U, S, R[j], poses[j], self.L[j] + delta, sl, P)
            for q, (o, dd) in enumerate(lasers):
                norm = np.linalg.norm(dd)
                dhat = dd / norm
                Ro, Rd = R[j] @ o, R[j] @ dhat
                D = Rd @ self.nu
                ds_dp = -self.nu / D
                ds_dw = -np.cross(Ro, self.nu) / D - s[j, q] * np.cross(Rd, self.nu) / D
                row = ds_dp @ dx[:3] + ds_dw @ dx[3:]
                if "laser_mounting" in sl:
                    start = sl["laser_mounting"].start + 6 * q
                    nuR = self.nu @ R[j]
                    row[start : start + 3] += -nuR / D
                    row[start + 3 : start + 6] += (-s[j, q] * nuR / D) @ ((np.eye(3) - np.outer(dhat, dhat)) / norm)
                J[j * k + q] = row
        return np.r_[J, self.G]


def calibrate_laser_plane(
    nominal_robot: CableRobot,
    lengths: np.ndarray,
    distances: np.ndarray,
    lasers: Sequence[Laser],
    plane: Plane = BASE_PLANE,
    parameters: Sequence[str] = ("frame_anchors",),
    *,
    fixed_orientation: bool = False,
    gauge_weight: float = 1e3,
    max_nfev: int = 100,
    accept_rms: float = 2e-4,
    restarts: int = 0,
    restart_scale: float = 5e-3,
    progress=None,
) -> CalibrationResult:
    """Identifies ``parameters`` from laser distances to a plane (paper eq. 4, made to work).

    Args:
        nominal_robot: the model before calibration.
        lengths: (M, n) commanded cable lengths of the M poses.
        distances: (M, k) readings of the k lasers (m).
        lasers: k (origin_P, direction_P) pairs in the platform frame.
        plane: (normal_W, offset) of the plane {x : normal . x = offset}.
        parameters: blocks among :data:`PARAMETERS`.
        fixed_orientation: treat the robot as a 3-DoF Cartesian mechanism whose
            orientation is held at zero (the paper's working case).
        gauge_weight: weight of the convention rows fixing the gauge.
        accept_rms: a fit leaving an RMS residual above this (m) is taken as a
            local minimum (the readings' noise is far smaller) and the solve is
            restarted from ``restarts`` seeded random starts of scale
            ``restart_scale`` (m); the best fit is kept.
        progress: called with the fraction of the evaluation budget used.
    """
    L = _check_lengths(nominal_robot, lengths)
    lasers = _check_lasers(lasers)
    plane = _check_plane(plane)
    s_meas = np.asarray(distances, float)
    if s_meas.shape != (L.shape[0], len(lasers)):
        raise CalibrationError(f"distances: expected shape ({L.shape[0]}, {len(lasers)}), got {s_meas.shape}")
    if not np.all(np.isfinite(s_meas)):
        raise CalibrationError("distances: contains a non-finite number")
    unknown = set(parameters) - set(PARAMETERS)
    if unknown or not parameters:
        raise CalibrationError(f"parameters: choose from {', '.join(PARAMETERS)}; got {list(parameters)}")
    layout = _Layout(tuple(b for b in PARAMETERS if b in parameters), nominal_robot.n_cables, len(lasers))
    problem = _LaserProblem(nominal_robot, L, s_meas, lasers, plane, layout, gauge_weight, fixed_orientation)
    theta0 = np.zeros(layout.total)
    before = problem.evaluate(theta0, False)[: s_meas.size]
    cache: dict = {}

    def fun(theta):
        r, J = problem.evaluate(theta, True)
        cache["J"] = J
        cache["calls"] = cache.get("calls", 0) + 1
        if progress:
            progress(min(1.0, cache["calls"] / (max_nfev * (1 + restarts))))
        return r

    def solve(start):
        return least_squares(fun, start, jac=lambda theta: cache["J"], max_nfev=max_nfev, **_SOLVER)

    sol = solve(theta0)
    starts = np.random.default_rng(0)
    for _ in range(restarts):
        if np.sqrt(np.mean(sol.fun[: s_meas.size] ** 2)) <= accept_rms:
            break
        trial = solve(starts.normal(0.0, restart_scale, theta0.size))
        if trial.cost < sol.cost:
            sol = trial
    r, J = problem.evaluate(sol.x, True)
    gauge = problem.G.shape[0]
    result = _result(nominal_robot, layout, sol, r[: s_meas.size], before, J[: s_meas.size], gauge, L.shape[0], lasers)
    return dataclasses.replace(result, fit_ok=result.residual_rms_after <= accept_rms)


def _result(nominal, layout, sol, r_after, r_before, J_meas, gauge, M, lasers) -> CalibrationResult:
    U, S, delta, lasers_c = _unpack(sol.x, layout, nominal, lasers)
    report = identifiability(J_meas, gauge, M)
    dof = max(r_after.size - report.rank, 1)
    sigma2 = float(r_after @ r_after) / dof
    cov = sigma2 * np.linalg.pinv(J_meas.T @ J_meas, rcond=1e-12)
    names = layout.names(nominal)
    robot = nominal.replace(frame_anchors=U, platform_anchors=S)
    return CalibrationResult(
        robot=robot,
        estimates=dict(zip(names, sol.x.tolist(), strict=True)),
        std=dict(zip(names, np.sqrt(np.maximum(np.diag(cov), 0.0)).tolist(), strict=True)),
        lasers=[(o, d / np.linalg.norm(d)) for o, d in lasers_c],
        length_offsets=delta,
        residual_rms_before=float(np.sqrt(np.mean(r_before**2))),
        residual_rms_after=float(np.sqrt(np.mean(r_after**2))),
        report=report,
        iterations=int(sol.nfev),
    )


# ---------------------------------------------------------- self-calibration
def calibrate_self(
    nominal_robot: CableRobot,
    lengths: np.ndarray,
    parameters: Sequence[str] = ("frame_anchors", "length_offsets"),
    *,
    gauge_weight: float = 1e3,
    max_nfev: int = 300,
) -> CalibrationResult:
    """Self-calibration from redundant cable lengths alone (no laser).

    With n > 6 cables each pose gives n - 6 consistency conditions: the
    measured lengths (encoder readings L_j + delta) must be those of one rigid
    pose. Minimises the FK residuals l_i(x_j) - (L_ij + delta_i) over the poses
    and the parameters; the frame's rigid motion (6 directions) is the gauge.
    """
    L = _check_lengths(nominal_robot, lengths)
    unknown = set(parameters) - {"frame_anchors", "platform_anchors", "length_offsets"}
    if unknown or not parameters:
        raise CalibrationError("parameters: choose from frame_anchors, platform_anchors, length_offsets")
    n = nominal_robot.n_cables
    M = L.shape[0]
    if n <= 6:
        raise CalibrationError("self-calibration needs redundant cables (n > 6)")
    layout = _Layout(tuple(b for b in PARAMETERS if b in parameters), n, 0)
    G = gauge_weight * _gauge_rows(layout, nominal_robot, "spatial")
    poses0 = _fk_poses(nominal_robot, L, None)
    P = layout.total

    def residual_and_jacobian(z):
        theta, poses = z[:P], z[P:].reshape(M, 6)
        U, S, delta, _ = _unpack(theta, layout, nominal_robot, [])
        R = rotation_matrices(poses[:, 3:])
        B = poses[:, None, :3] + np.einsum("mab,ib->mia", R, S)
        d = B - U[None]
        l = np.linalg.norm(d, axis=2)
        nv = d / l[..., None]
        r = (l - (L + delta)).ravel()
        J = np.zeros((M * n, P + 6 * M))
        sl = layout.slices()
        rows = np.arange(M * n).reshape(M, n)
        for i in range(n):
            if "frame_anchors" in sl:
                J[rows[:, i], sl["frame_anchors"].start + 3 * i : sl["frame_anchors"].start + 3 * i + 3] = -nv[:, i]
            if "platform_anchors" in sl:
                cols = slice(sl["platform_anchors"].start + 3 * i, sl["platform_anchors"].start + 3 * i + 3)
                J[rows[:, i], cols] = np.einsum("ma,mab->mb", nv[:, i], R)
            if "length_offsets" in sl:
                J[rows[:, i], sl["length_offsets"].start + i] = -1.0
        b = np.einsum("mab,ib->mia", R, S)
        # Poses are [p; rpy]: d l / d rpy = (b x n)^T E(rpy), with w = E(rpy) rpy_dot.
        E = _rpy_rate_matrices(poses[:, 3:])
        Jx = np.concatenate([nv, np.einsum("mia,mab->mib", np.cross(b, nv), E)], axis=2)  # (M, n, 6)
        for j in range(M):
            J[rows[j], P + 6 * j : P + 6 * j + 6] = Jx[j]
        Gz = np.c_[G, np.zeros((G.shape[0], 6 * M))]
        return np.r_[r, Gz @ z], np.r_[J, Gz]

    state: dict = {}

    def fun(z):
        r, J = residual_and_jacobian(z)
        state["J"] = J
        return r

    z0 = np.r_[np.zeros(P), poses0.ravel()]
    sol = least_squares(fun, z0, jac=lambda z: state["J"], max_nfev=max_nfev, **_SOLVER)
    r_after, J = residual_and_jacobian(sol.x)
    r_before, _ = residual_and_jacobian(z0)
    # Identifiability of the parameters with the poses eliminated (Schur complement of the pose block).
    Jm = J[: M * n]
    Jt, Jp = Jm[:, :P], Jm[:, P:]
    Jt_reduced = Jt - Jp @ np.linalg.lstsq(Jp, Jt, rcond=None)[0]
    sol.x = sol.x[:P]
    return _result(nominal_robot, layout, sol, r_after[: M * n], r_before[: M * n], Jt_reduced, G.shape[0], M, [])


def _rpy_rate_matrices(rpy: np.ndarray) -> np.ndarray:
    """E(rpy) (M, 3, 3) with w_W = E rpy_dot for R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cp, sp = np.cos(rpy[:, 1]), np.sin(rpy[:, 1])
    cy, sy = np.cos(rpy[:, 2]), np.sin(rpy[:, 2])
    E = np.zeros((rpy.shape[0], 3, 3))
    E[:, 0, 0], E[:, 0, 1] = cy * cp, -sy
    E[:, 1, 0], E[:, 1, 1] = sy * cp, cy
    E[:, 2, 0], E[:, 2, 2] = -sp, 1.0
    return E


# -------------------------------------------------------------- evaluation
def align_frame(estimated: np.ndarray, true: np.ndarray, dims: str = "planar") -> np.ndarray:
    """``estimated`` (n, 3) moved by the rigid motion (planar: x, y, yaw; spatial: SE(3)) that best fits ``true``."""
    ce, ct = estimated.mean(axis=0), true.mean(axis=0)
    A, B = estimated - ce, true - ct
    if dims == "planar":
        angle = np.arctan2(np.sum(A[:, 0] * B[:, 1] - A[:, 1] * B[:, 0]), np.sum(A[:, 0] * B[:, 0] + A[:, 1] * B[:, 1]))
        Rz = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
        out = A @ Rz.T + np.r_[ct[:2], ce[2]]
        return out
    U_, _, Vt = np.linalg.svd(A.T @ B)
    D = np.diag([1, 1, np.sign(np.linalg.det(Vt.T @ U_.T))])
    return A @ (Vt.T @ D @ U_.T).T + ct


def pose_errors(
    model: CableRobot,
    true_robot: CableRobot,
    poses: np.ndarray,
    length_offsets_model: np.ndarray | None = None,
    length_offsets_true: np.ndarray | None = None,
) -> np.ndarray:
    """Position error (m) per pose when ``model`` commands the true robot to ``poses`` (N, 6)."""
    L = inverse_kinematics(model, poses) - (0.0 if length_offsets_model is None else length_offsets_model)
    reached = _fk_poses(true_robot, L + (0.0 if length_offsets_true is None else length_offsets_true), poses)
    return np.linalg.norm(reached[:, :3] - poses[:, :3], axis=1)


def select_poses(
    nominal_robot: CableRobot,
    candidates: np.ndarray,
    count: int,
    lasers: Sequence[Laser],
    plane: Plane = BASE_PLANE,
    parameters: Sequence[str] = ("frame_anchors",),
    start: int | None = None,
) -> np.ndarray:
    """Greedy choice of ``count`` poses from ``candidates`` (C, 6) maximising the observability index.

    Each step adds the candidate whose rows most increase the product of the
    identifiable singular values (log det of J^T J on the identifiable
    subspace, the gauge fixed). Returns the chosen indices.
    """
    L = inverse_kinematics(nominal_robot, candidates)
    s = laser_readings(candidates, _check_lasers(lasers), plane)
    layout = _Layout(tuple(b for b in PARAMETERS if b in parameters), nominal_robot.n_cables, len(lasers))
    problem = _LaserProblem(nominal_robot, L, s, _check_lasers(lasers), _check_plane(plane), layout, 1.0, False)
    _, J = problem.evaluate(np.zeros(layout.total), True)
    k = len(lasers)
    G = J[L.shape[0] * k :]
    rows = J[: L.shape[0] * k].reshape(L.shape[0], k, -1)
    chosen: list[int] = [] if start is None else [start]
    info = G.T @ G
    for j in chosen:
        info += rows[j].T @ rows[j]
    while len(chosen) < count:
        best, best_score = -1, -np.inf
        for j in range(L.shape[0]):
            if j in chosen:
                continue
            score = np.linalg.slogdet(info + rows[j].T @ rows[j] + 1e-12 * np.eye(info.shape[0]))[1]
            if score > best_score:
                best, best_score = j, score
        chosen.append(best)
        info += rows[best].T @ rows[best]
    return np.array(chosen)


# ------------------------------------------------------------ rigs and data
def laser_rig(name: str, robot: CableRobot) -> list[Laser]:
    """Built-in laser rigs on the platform's bottom face: "one" (the paper's, straight down) or "three".

    "three": one laser at each of three bottom corners, tilted outwards by
    about 27 degrees in directions 120 degrees apart, so no two are parallel.
    """
    lo, hi = robot.platform_box
    z = lo[2]
    if name == "one":
        return [(np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, z]), np.array([0.0, 0.0, -1.0]))]
    if name == "three":
        corners = [np.array([hi[0], hi[1], z]), np.array([lo[0], hi[1], z]), np.array([lo[0], lo[1], z])]
        dirs = [np.array([0.5, 0.0, -1.0]), np.array([-0.25, 0.433, -1.0]), np.array([-0.25, -0.433, -1.0])]
        return [(c, d / np.linalg.norm(d)) for c, d in zip(corners, dirs, strict=True)]
    raise CalibrationError(f"laser rig: unknown {name!r}; choose one or three")


def read_calibration_csv(path: str, robot: CableRobot, lasers: int) -> tuple[np.ndarray, np.ndarray]:
    """Reads (lengths (M, n), distances (M, k)) from a CSV: a header line, then n lengths and k distances a row (m)."""
    try:
        with open(path, encoding="utf-8") as f:
            header = f.readline()
            rows = [line for line in f if line.strip()]
    except OSError as e:
        raise CalibrationError(f"{path}: cannot be read ({e.strerror})") from None
    expected = robot.n_cables + lasers
    if not header.strip():
        raise CalibrationError(f"{path}: empty file; expected a header and rows of {expected} numbers")
    data = []
    for number, line in enumerate(rows, start=2):
        cells = line.strip().split(",")
        if len(cells) != expected:
            raise CalibrationError(
                f"{path}: line {number}: expected {expected} columns ({robot.n_cables} lengths, "
                f"{lasers} distances), got {len(cells)}"
            )
        try:
            values = [float(c) for c in cells]
        except ValueError:
            raise CalibrationError(f"{path}: line {number}: not a number in {line.strip()!r}") from None
        if not np.all(np.isfinite(values)):
            raise CalibrationError(f"{path}: line {number}: contains NaN or infinity")
        data.append(values)
    if len(data) < 2:
        raise CalibrationError(f"{path}: needs at least two rows of data")
    array = np.array(data)
    return array[:, : robot.n_cables], array[:, robot.n_cables :]
