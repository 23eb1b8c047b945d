"""The joint identification problem both calibrations solve: parameters and poses together.

One calibration pose j: the robot holds a pose x_j (near one the nominal
model was sent to) with every cable taut, so its encoders read the true
robot's cable lengths there less their zero offsets: L_j + delta = l(x_j).

Identification (paper eq. 4, with the plain difference of the readings rather
than the paper's phi = d_exp^2 - d_mes^2: the same zero, better scaled) is one
sparse least-squares problem over the parameters and all M poses together:
the residuals are the readings' errors s(x_j) - s_meas (k per pose) and the
cable lengths the true robot must have, l(x_j) - L_j - delta (n per pose),
started from the nominal model's FK poses, with an analytic sparse Jacobian
(scipy's least_squares, trust region, x_scale="jac"). The first version of
this module recomputed each pose by FK inside every residual and assumed the
robot sat at the least-squares pose of *commanded* lengths; on the seed robot,
whose yaw the cable lengths barely see near level, that pose swings 20 to 30
degrees for 5 mm anchor errors, and the fit stopped in local minima
(docs/calibration.md). The report's identification Jacobian is the reduced
one: per pose, the rows against theta with the pose's own columns projected out.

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
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import least_squares

from cdpr_drake.calibration.lasers import Laser
from cdpr_drake.common.errors import CalibrationError
from cdpr_drake.kinematics.loop_closure import forward_kinematics
from cdpr_drake.kinematics.pose import rotation_matrices
from cdpr_drake.model.robot import CableRobot

PARAMETERS = ("frame_anchors", "platform_anchors", "length_offsets", "laser_mounting")
# least_squares settings of both identifications: trust region, Jacobian scaling, run to convergence.
_SOLVER = dict(method="trf", x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15)


def check_lengths(robot: CableRobot, lengths) -> np.ndarray:
    L = np.asarray(lengths, float)
    if L.ndim != 2 or L.shape[1] != robot.n_cables:
        raise CalibrationError(f"lengths: expected shape (M, {robot.n_cables}), got {L.shape}")
    if not np.all(np.isfinite(L)):
        raise CalibrationError("lengths: contains a non-finite number")
    return L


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


def gauge_rows(layout: _Layout, robot: CableRobot, dims: str) -> np.ndarray:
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
        residual_rms_before, residual_rms_after: RMS of the measurement residuals
            (readings and weighted lengths) at the start and at the solution (m).
        report: the identifiability of the chosen poses at the solution.
        iterations: function evaluations of the solver.
        fit_ok: the fit is to be used: identifiable, and the readings' and the
            lengths' RMS residuals came down to ``accept_rms`` (a larger one means
            the solver stopped in a local minimum).
        readings_rms, lengths_rms: RMS residual of the laser readings and of the
            cable lengths at the solution (m).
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
    readings_rms: float = 0.0
    lengths_rms: float = 0.0


# ------------------------------------------------------------- the pose model
def _fk_position_only(U, S, L, guesses):
    """FK of a 3-DoF Cartesian mechanism: orientation held at zero, position by Gauss-Newton (M, 6)."""
    poses = np.array(guesses, float)
    poses[:, 3:] = 0.0
    for _ in range(30):
        d = poses[:, None, :3] + S[None] - U[None]
        l = np.linalg.norm(d, axis=2)
        n = d / l[..., None]
        step = np.linalg.solve(np.einsum("mia,mib->mab", n, n), np.einsum("mia,mi->ma", n, l - L)[..., None])[..., 0]
        poses[:, :3] -= step
        if np.abs(step).max() < 1e-13:
            break
    return poses


@dataclass(frozen=True)
class _Lengths:
    """The length residuals rho = l(x; U, S) - (L + delta) (M, n) at M poses and their derivatives.

    rho_x (M, n, 6) along the twist [dp; dw] is J (paper eq. 2); rho_theta (M, n, P).
    """

    rho: np.ndarray
    rho_x: np.ndarray
    rho_theta: np.ndarray


def _lengths(U, S, delta, L, p, R, layout: _Layout) -> _Lengths:
    M, n = L.shape
    sl = layout.slices()
    b = np.einsum("mab,ib->mia", R, S)  # R S_i, (M, n, 3)
    d = p[:, None, :] + b - U[None]
    l = np.linalg.norm(d, axis=2)
    nv = d / l[..., None]
    rho_theta = np.zeros((M, n, layout.total))
    cable = np.arange(n)
    nR = np.einsum("mia,mab->mib", nv, R)  # d l_i / d S_i
    for a in range(3):
        if "frame_anchors" in sl:
            rho_theta[:, cable, sl["frame_anchors"].start + 3 * cable + a] = -nv[..., a]
        if "platform_anchors" in sl:
            rho_theta[:, cable, sl["platform_anchors"].start + 3 * cable + a] = nR[..., a]
    if "length_offsets" in sl:
        rho_theta[:, cable, sl["length_offsets"].start + cable] = -1.0
    return _Lengths(l - (L + delta), np.concatenate([nv, np.cross(b, nv)], axis=2), rho_theta)


@dataclass(frozen=True)
class _Readings:
    """Laser readings s (M, k) and their derivatives: s_x (M, k, 6) along the twist, s_theta (M, k, P)."""

    s: np.ndarray
    s_x: np.ndarray
    s_theta: np.ndarray


def _readings(p, R, lasers, nu, c, layout: _Layout) -> _Readings:
    M, k = p.shape[0], len(lasers)
    sl = layout.slices()
    s = np.empty((M, k))
    s_x = np.empty((M, k, 6))
    s_theta = np.zeros((M, k, layout.total))
    for q, (o, dd) in enumerate(lasers):
        norm = np.linalg.norm(dd)
        dhat = dd / norm
        Ro, Rd = R @ o, R @ dhat  # (M, 3)
        D = Rd @ nu
        if np.any(np.abs(D) < 1e-9):
            raise CalibrationError(f"laser {q}: parallel to the plane at some pose; it never hits it")
        s[:, q] = (c - (p + Ro) @ nu) / D
        s_x[:, q, :3] = -nu / D[:, None]
        s_x[:, q, 3:] = (-np.cross(Ro, nu) - s[:, q, None] * np.cross(Rd, nu)) / D[:, None]
        if "laser_mounting" in sl:
            start = sl["laser_mounting"].start + 6 * q
            nuR = nu @ R  # (M, 3)
            s_theta[:, q, start : start + 3] = -nuR / D[:, None]
            s_theta[:, q, start + 3 : start + 6] = (-(s[:, q] / D)[:, None] * nuR) @ (
                (np.eye(3) - np.outer(dhat, dhat)) / norm
            )
    return _Readings(s, s_x, s_theta)


# ------------------------------------------------------------- identification
_DENSE_MAX = 4_000_000  # Jacobian entries up to which the trust region is solved exactly (dense)


class JointProblem:
    """Identification with the M poses as unknowns beside the parameters theta.

    z = [theta (P); x_1 .. x_M], x_j = [p; rpy] (6) or [p] (3, fixed orientation).
    Residuals per pose: the k laser readings' errors s(x_j) - s_meas (none in
    self-calibration), then w (l(x_j) - L_j - delta), the cable lengths the
    true robot has at x_j against its encoder readings L_j; then the gauge
    rows. The Jacobian is analytic and sparse: each pose's rows touch theta
    and that pose's own columns only.
    """

    def __init__(self, robot, lengths, distances, lasers, plane, layout, gauge, dof, length_weight=1.0, poses=None):
        self.robot, self.L, self.s_meas = robot, lengths, distances
        self.lasers, (self.nu, self.c) = lasers, plane
        self.layout, self.dof, self.w = layout, dof, length_weight
        self.G = gauge
        (M, n), k, P = lengths.shape, distances.shape[1], layout.total
        if poses is None and dof == 3:
            home = np.tile(robot.home_pose, (M, 1))
            poses = _fk_position_only(robot.frame_anchors, robot.platform_anchors, lengths, home)
        elif poses is None:
            # The least-squares pose reached from home (see calibrate_laser_plane for the retry).
            home = np.tile(robot.home_pose, (M, 1))
            poses = forward_kinematics(robot, lengths, initial_guess=home, fallback=False).pose
        self.z0 = np.r_[np.zeros(P), np.asarray(poses)[:, :dof].ravel()]
        self.k = k
        rows_per_pose = k + n
        rows = np.arange(M * rows_per_pose).reshape(M, rows_per_pose, 1)
        own = P + dof * np.arange(M)[:, None] + np.arange(dof)
        cols = np.concatenate([np.broadcast_to(np.arange(P), (M, P)), own], axis=1)[:, None, :]
        self._rows = np.broadcast_to(rows, (M, rows_per_pose, P + dof)).ravel()
        self._cols = np.broadcast_to(cols, (M, rows_per_pose, P + dof)).ravel()
        self._gauge = sparse.csr_matrix(np.c_[self.G, np.zeros((self.G.shape[0], dof * M))])
        self.shape = (M * rows_per_pose + self.G.shape[0], P + dof * M)

    def _terms(self, z):
        P, M = self.layout.total, self.L.shape[0]
        theta, x = z[:P], np.zeros((M, 6))
        x[:, : self.dof] = z[P:].reshape(M, self.dof)
        U, S, delta, lasers = _unpack(theta, self.layout, self.robot, self.lasers)
        R = rotation_matrices(x[:, 3:])
        lengths = _lengths(U, S, delta, self.L, x[:, :3], R, self.layout)
        return theta, x, lengths, _readings(x[:, :3], R, lasers, self.nu, self.c, self.layout)

    def residual(self, z) -> np.ndarray:
        theta, _, lengths, read = self._terms(z)
        per_pose = np.concatenate([read.s - self.s_meas, self.w * lengths.rho], axis=1)
        return np.r_[per_pose.ravel(), self.G @ theta]

    def rms(self, z) -> tuple[float, float]:
        """RMS of the readings' and of the lengths' residuals (m) at z."""
        _, _, lengths, read = self._terms(z)
        readings = float(np.sqrt(np.mean((read.s - self.s_meas) ** 2))) if self.k else 0.0
        return readings, float(np.sqrt(np.mean(lengths.rho**2)))

    def _blocks(self, z):
        """Per pose, the rows against theta (M, k + n, P) and against its own coordinates (M, k + n, dof)."""
        _, x, lengths, read = self._terms(z)
        to_coords = np.zeros((x.shape[0], 6, 6))  # twist -> [p; rpy]: d/d rpy = d/dw E(rpy)
        to_coords[:, :3, :3] = np.eye(3)
        to_coords[:, 3:, 3:] = _rpy_rate_matrices(x[:, 3:])
        theta_rows = np.concatenate([read.s_theta, self.w * lengths.rho_theta], axis=1)
        x_rows = np.concatenate([read.s_x, self.w * lengths.rho_x], axis=1) @ to_coords
        return theta_rows, x_rows[..., : self.dof]

    def jacobian(self, z):
        theta_rows, x_rows = self._blocks(z)
        values = np.concatenate([theta_rows, x_rows], axis=2).ravel()
        J = sparse.csr_matrix(
            (values, (self._rows, self._cols)), shape=(self.shape[0] - self.G.shape[0], self.shape[1])
        )
        return sparse.vstack([J, self._gauge], format="csr")

    def reduced_jacobian(self, z) -> np.ndarray:
        """The identification Jacobian (M (k + n), P): d residual / d theta with each pose eliminated.

        Row block j is (I - X_j X_j^+) T_j, T_j and X_j the pose's rows against
        theta and against its own coordinates: what theta changes that no
        change of the pose could explain.
        """
        T, X = self._blocks(z)
        return (T - X @ (np.linalg.pinv(X) @ T)).reshape(-1, self.layout.total)

    def solve(self, max_nfev: int, progress=None):
        calls = [0]

        def fun(z):
            calls[0] += 1
            if progress:
                progress(min(1.0, calls[0] / max_nfev))
            return self.residual(z)

        # The exact trust-region solver (dense) where it fits; LSMR's inexact steps on the sparse
        # matrix take more evaluations to the same point.
        dense = self.shape[0] * self.shape[1] <= _DENSE_MAX
        jac = (lambda z: self.jacobian(z).toarray()) if dense else self.jacobian
        return least_squares(fun, self.z0, jac=jac, max_nfev=max_nfev, **_SOLVER)


def solve_and_report(problem: JointProblem, nominal, layout, lasers, max_nfev, accept_rms, progress):
    sol = problem.solve(max_nfev, progress)
    theta = sol.x[: layout.total]
    r_after, r_before = problem.residual(sol.x), problem.residual(problem.z0)
    measured = slice(0, r_after.size - problem.G.shape[0])
    result = _result(
        nominal,
        layout,
        theta,
        int(sol.nfev),
        r_after[measured],
        r_before[measured],
        problem.reduced_jacobian(sol.x),
        problem.G.shape[0],
        problem.L.shape[0],
        lasers,
    )
    readings, lengths = problem.rms(sol.x)
    fit_ok = max(readings, lengths) <= accept_rms and result.report.identifiable
    return dataclasses.replace(result, fit_ok=bool(fit_ok), readings_rms=readings, lengths_rms=lengths)


def parameter_layout(parameters, allowed, robot: CableRobot, k: int) -> _Layout:
    unknown = set(parameters) - set(allowed)
    if unknown or not parameters:
        raise CalibrationError(f"parameters: choose from {', '.join(allowed)}; got {list(parameters)}")
    return _Layout(tuple(b for b in PARAMETERS if b in parameters), robot.n_cables, k)


def require_identifiable(problem: JointProblem, allow: bool, what: str) -> None:
    setup = identifiability(problem.reduced_jacobian(problem.z0), problem.G.shape[0], problem.L.shape[0])
    if not setup.identifiable and not allow:
        raise CalibrationError(
            f"{what} cannot identify {', '.join(problem.layout.blocks)} ({setup.summary()}): "
            "add poses or lasers, or calibrate fewer parameters"
        )


def _result(nominal, layout, theta, nfev, r_after, r_before, J_meas, gauge, M, lasers) -> CalibrationResult:
    U, S, delta, lasers_c = _unpack(theta, layout, nominal, lasers)
    report = identifiability(J_meas, gauge, M)
    dof = max(r_after.size - report.rank, 1)
    sigma2 = float(r_after @ r_after) / dof
    cov = sigma2 * np.linalg.pinv(J_meas.T @ J_meas, rcond=1e-12)
    names = layout.names(nominal)
    robot = nominal.replace(frame_anchors=U, platform_anchors=S)
    return CalibrationResult(
        robot=robot,
        estimates=dict(zip(names, theta.tolist(), strict=True)),
        std=dict(zip(names, np.sqrt(np.maximum(np.diag(cov), 0.0)).tolist(), strict=True)),
        lasers=[(o, d / np.linalg.norm(d)) for o, d in lasers_c],
        length_offsets=delta,
        residual_rms_before=float(np.sqrt(np.mean(r_before**2))),
        residual_rms_after=float(np.sqrt(np.mean(r_after**2))),
        report=report,
        iterations=nfev,
    )


def _rpy_rate_matrices(rpy: np.ndarray) -> np.ndarray:
    """E(rpy) (M, 3, 3) with w_W = E rpy_dot for R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cp, sp = np.cos(rpy[:, 1]), np.sin(rpy[:, 1])
    cy, sy = np.cos(rpy[:, 2]), np.sin(rpy[:, 2])
    E = np.zeros((rpy.shape[0], 3, 3))
    E[:, 0, 0], E[:, 0, 1] = cy * cp, -sy
    E[:, 1, 0], E[:, 1, 1] = sy * cp, cy
    E[:, 2, 0], E[:, 2, 2] = -sp, 1.0
    return E
