"""The joint identification problem both calibrations solve: parameters and poses together.

One calibration pose j: the robot holds a pose x_j (near one the nominal
model was sent to) with every cable taut, so its encoders read the true
robot's cable lengths there less their zero offsets: L_j + delta = l(x_j).

Identification (paper eq. 4, with the plain difference of the readings rather
than the paper's phi = d_exp^2 - d_mes^2: the same zero, better scaled) is one
least-squares problem over the parameters and all M poses together: the
residuals are the readings' errors s(x_j) - s_meas (k per pose) and the cable
lengths the true robot must have, l(x_j) - L_j - delta (n per pose), each
over its sensor's noise, with an analytic Jacobian. It is solved by
Levenberg-Marquardt with the poses eliminated at each step (the Schur
complement, as in bundle adjustment: :meth:`JointProblem.solve`). The report's
identification Jacobian is the reduced one: per pose, the rows against theta
with the pose's own columns projected out.

Starts (:func:`solve_from_starts`). The encoder lengths are inconsistent for
the nominal model by the very errors being identified, so its FK poses can be
tens of degrees off (on the seed robot, whose yaw the lengths barely see near
level, 20 to 40 degrees for 5 mm anchor errors) and one start can end in a
local minimum. The fit is run from several starts and the lowest cost kept:
the commanded poses (when given); the nominal model's FK poses reached from
home; its globally best FK poses; and a continuation, the same problem with
the orientation held at zero (a 3-DoF fit, whose parameters land near the
truth's basin), then the poses by FK of that model. docs/calibration.md has
the study behind the choice.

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
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import least_squares

from cdpr_drake.calibration.lasers import Laser
from cdpr_drake.common.errors import CalibrationError, CdprError
from cdpr_drake.kinematics.loop_closure import fk_with_anchors, forward_kinematics
from cdpr_drake.kinematics.pose import rotation_matrices
from cdpr_drake.model.robot import CableRobot

PARAMETERS = ("frame_anchors", "platform_anchors", "length_offsets", "laser_mounting")
# The outer solve of variable projection: MINPACK, run to convergence (its own tests stop it).
_PROJECTED = dict(xtol=1e-15, ftol=1e-15, gtol=1e-15)
_PROJECTED_ROUNDS = 3
_POLISH_NFEV = 60  # the joint polish after a projection: near a minimum it converges in a few steps
_OUTER_NFEV = 100  # evaluations of one projection round (a start that needs more is in the wrong place)
# The first Levenberg-Marquardt damping, relative to the normal matrix's diagonal: a cautious first step.
# (One seeded case from the commanded poses ends in a local minimum with 1e-3, 0.1, 1 or 10 alike, where
# scipy's trust region did not; the starts and branch moves of solve_from_starts are what reach it.)
_FIRST_DAMPING = 1.0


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
        fit_ok: the fit is to be used: identifiable, finite, and the readings' and
            the lengths' RMS residuals came down to the noise (:func:`acceptance`;
            a larger one means no start reached the global minimum, or the data
            do not fit the model).
        readings_rms, lengths_rms: RMS residual of the laser readings and of the
            cable lengths at the solution (m).
        start: the start the kept fit came from; starts_tried: how many were run.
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
    start: str = ""
    starts_tried: int = 1


# ------------------------------------------------------------- the pose model
def _fk_position_only(U, S, L, guesses):
    """FK of a 3-DoF Cartesian mechanism: orientation held at zero, position by Gauss-Newton (M, 6)."""
    poses = np.array(guesses, float)
    poses[:, 3:] = 0.0
    for _ in range(30):
        d = poses[:, None, :3] + S[None] - U[None]
        l = np.maximum(np.linalg.norm(d, axis=2), 1e-300)
        n = d / l[..., None]
        # Damped a little (1e-12 of the trace): lengths no position has can make n^T n singular.
        H = np.einsum("mia,mib->mab", n, n) + 1e-12 * L.shape[1] * np.eye(3)
        step = np.linalg.solve(H, np.einsum("mia,mi->ma", n, l - L)[..., None])[..., 0]
        if not np.all(np.isfinite(step)):
            break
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
            # The least-squares pose reached from home: the second of the default starts.
            home = np.tile(robot.home_pose, (M, 1))
            poses = forward_kinematics(robot, lengths, initial_guess=home, fallback=False).pose
        self.z0 = np.r_[np.zeros(P), np.asarray(poses)[:, :dof].ravel()]
        self.k = k
        rows_per_pose = k + n
        self.rows = rows_per_pose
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
        _, theta_rows, x_rows = self._linearized(z)
        return theta_rows, x_rows

    def _linearized(self, z):
        """The residuals per pose (M, k + n) and their rows against theta and the pose (see :meth:`_blocks`)."""
        _, x, lengths, read = self._terms(z)
        to_coords = np.zeros((x.shape[0], 6, 6))  # twist -> [p; rpy]: d/d rpy = d/dw E(rpy)
        to_coords[:, :3, :3] = np.eye(3)
        to_coords[:, 3:, 3:] = _rpy_rate_matrices(x[:, 3:])
        per_pose = np.concatenate([read.s - self.s_meas, self.w * lengths.rho], axis=1)
        theta_rows = np.concatenate([read.s_theta, self.w * lengths.rho_theta], axis=1)
        x_rows = np.concatenate([read.s_x, self.w * lengths.rho_x], axis=1) @ to_coords
        return per_pose, theta_rows, x_rows[..., : self.dof]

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

    def solve(self, max_nfev: int, progress=None, z0: np.ndarray | None = None) -> Solution:
        """Levenberg-Marquardt from ``z0`` (default :attr:`z0`), each step by the Schur complement.

        The normal equations are block-arrow: theta against every pose, each
        pose against itself only. Each step eliminates the poses (a 6 x 6
        system each, batched) and solves the reduced P x P system for theta,
        then back-substitutes the poses: the cost of a step grows with M, not
        with M^2 (bundle adjustment's reduced camera system). Damping by
        Marquardt's scaling (the normal matrix's diagonal), updated by
        Nielsen's rule.
        """
        P, dof = self.layout.total, self.dof
        G = self.G
        z = np.array(self.z0 if z0 is None else z0, float)
        calls = [0]

        def evaluate(z):
            calls[0] += 1
            if progress:
                progress(min(1.0, calls[0] / max_nfev))
            try:
                with np.errstate(all="ignore"):
                    res, T, X = self._linearized(z)
            except CalibrationError:  # a step that turns a laser parallel to the plane is no step
                return np.inf, None, None, None, None
            gauge = G @ z[:P]
            with np.errstate(all="ignore"):
                cost = 0.5 * (float(np.sum(res**2)) + float(gauge @ gauge))
            return cost, res, T, X, gauge

        cost, res, T, X, gauge = evaluate(z)
        if not np.isfinite(cost):
            return Solution(z, calls[0], cost, False)
        mu, nu, converged = _FIRST_DAMPING, 2.0, False
        eye = np.eye(dof)
        while calls[0] < max_nfev and not converged:
            T_all = T.reshape(-1, P)
            Tt = T.transpose(0, 2, 1)
            Xt = X.transpose(0, 2, 1)
            H_tt = T_all.T @ T_all + G.T @ G
            H_tx = Tt @ X  # (M, P, dof)
            H_xx = Xt @ X  # (M, dof, dof)
            g_t = T_all.T @ res.ravel() + G.T @ gauge
            g_x = (Xt @ res[:, :, None])[:, :, 0]
            D_t = np.maximum(np.diag(H_tt), 1e-30)
            D_x = np.maximum(np.diagonal(H_xx, axis1=1, axis2=2), 1e-30)
            while calls[0] < max_nfev:
                A = H_xx + mu * D_x[:, :, None] * eye
                try:
                    A_inv = np.linalg.inv(A)
                    A_inv_H_xt = A_inv @ H_tx.transpose(0, 2, 1)  # (M, dof, P)
                    A_inv_g_x = (A_inv @ g_x[:, :, None])[:, :, 0]
                    H_tx_all = H_tx.transpose(1, 0, 2).reshape(P, -1)  # (P, M dof)
                    S = H_tt + np.diag(mu * D_t) - H_tx_all @ A_inv_H_xt.reshape(-1, P)
                    b = -g_t + H_tx_all @ A_inv_g_x.ravel()
                    d_t = np.linalg.solve(S, b) if P else np.zeros(0)
                except np.linalg.LinAlgError:  # singular in floating point: damp more
                    mu, nu = mu * nu, nu * 2.0
                    if mu > 1e20:
                        converged = True
                        break
                    continue
                d_x = -(A_inv_g_x + A_inv_H_xt @ d_t)
                step = np.r_[d_t, d_x.ravel()]
                if np.linalg.norm(step) <= 1e-14 * (np.linalg.norm(z) + 1e-14):
                    converged = True
                    break
                g = np.r_[g_t, g_x.ravel()]
                predicted = 0.5 * float(step @ (mu * np.r_[D_t, D_x.ravel()] * step - g))
                trial = evaluate(z + step)
                gain = (cost - trial[0]) / predicted if predicted > 0 and np.isfinite(trial[0]) else -1.0
                if gain > 0:
                    converged = cost - trial[0] <= 1e-12 * cost
                    z = z + step
                    cost, res, T, X, gauge = trial
                    mu *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
                    nu = 2.0
                    break
                mu *= nu
                nu *= 2.0
                if mu > 1e20:
                    converged = True
                    break
        return Solution(z, calls[0], cost, converged)

    def solve_projected(self, max_nfev: int, progress=None, z0: np.ndarray | None = None) -> Solution:
        """Variable projection for lengths alone (no laser): the poses eliminated exactly, then polished.

        Each evaluation puts every pose at the current model's least-squares
        FK pose (the compiled FK, warm from the last), so the outer problem is
        over theta alone, its Jacobian the reduced one (Kaufman's); scipy's
        MINPACK Levenberg-Marquardt solves it. Where one pose's orientation is
        barely seen by the lengths (the seed robot's yaw near level) the joint
        problem crawls along the valley that eliminating the poses removes.
        The joint Levenberg-Marquardt (:meth:`solve`) then polishes theta and
        the poses together.
        """
        if self.k or self.dof != 6:
            raise CalibrationError("variable projection is for self-calibration: six-DoF poses, no laser")
        P, M = self.layout.total, self.L.shape[0]
        z = np.array(self.z0 if z0 is None else z0, float)
        state: dict[str, np.ndarray | None] = {"theta": None, "poses": z[P:].reshape(M, 6).copy()}

        def at(theta: np.ndarray) -> np.ndarray:
            if state["theta"] is None or not np.array_equal(state["theta"], theta):
                U, S, delta, _ = _unpack(theta, self.layout, self.robot, self.lasers)
                if not (np.all(np.isfinite(theta)) and np.all(self.L + delta >= 0)):
                    raise CalibrationError("the projection left the lengths' range")
                guess = state["poses"]
                assert guess is not None
                poses = fk_with_anchors(self.robot, U, S, self.L + delta, guess, 200)
                state["theta"], state["poses"] = theta.copy(), poses
            return np.r_[theta, np.asarray(state["poses"]).ravel()]

        calls = [0]

        def fun(theta):
            calls[0] += 1
            if progress:
                progress(min(1.0, calls[0] / (2 * max_nfev)))
            return self.residual(at(theta))

        def jac(theta):
            return np.vstack([self.reduced_jacobian(at(theta)), self.G])

        final, spent = None, 0
        for _ in range(_PROJECTED_ROUNDS):  # the polished point can restart the projection a little further on
            try:
                with np.errstate(all="ignore"):
                    outer = least_squares(
                        fun, z[:P], jac=jac, method="lm", max_nfev=min(max_nfev, _OUTER_NFEV), **_PROJECTED
                    )
                start = at(outer.x)
            except (CdprError, ValueError, np.linalg.LinAlgError):  # FK refused a model on the way: polish z
                start = z
            polish = (lambda f: progress(0.5 + 0.5 * f)) if progress else None
            step = self.solve(min(max_nfev, _POLISH_NFEV), polish, start)
            spent += step.nfev
            if final is not None and not step.cost < 0.5 * final.cost:
                final = step if step.cost < final.cost else final
                break
            final, z = step, step.x
            state["poses"] = z[P:].reshape(M, 6).copy()
            state["theta"] = None
        assert final is not None
        return Solution(final.x, calls[0] + spent, final.cost, final.converged)


@dataclass(frozen=True)
class Solution:
    """Where the solver stopped: z, the evaluations it used, the cost 0.5 |r|^2, and whether it converged."""

    x: np.ndarray
    nfev: int
    cost: float
    converged: bool


ACCEPT_FACTOR = 3.0
"""A fit is used when its RMS reading and length residuals are at most this many times the sensors' noise."""


@dataclass(frozen=True)
class Start:
    """A start of the joint problem: its name and a function making z0 (called only when tried)."""

    name: str
    make: Callable[[], np.ndarray]


def pose_start(problem: JointProblem, name: str, poses: np.ndarray) -> Start:
    """The start from ``poses`` (M, 6) with the nominal parameters."""
    return Start(name, lambda: np.r_[np.zeros(problem.layout.total), np.asarray(poses)[:, : problem.dof].ravel()])


def continuation_start(problem: JointProblem, max_nfev: int) -> Start:
    """The start from a fit with the orientation held at zero: its parameters, and the poses by FK of its model.

    Held level, each pose has only its position free, so the nominal model's
    length inconsistency cannot swing an orientation far; the parameters of
    that (biased) fit land in the basin of the full fit's global minimum.
    """

    def make() -> np.ndarray:
        level = JointProblem(
            problem.robot, problem.L, problem.s_meas, problem.lasers, (problem.nu, problem.c), problem.layout,
            problem.G, 3, problem.w,
        )  # fmt: skip
        z = level.solve(max_nfev).x
        theta, positions = z[: problem.layout.total], z[problem.layout.total :].reshape(-1, 3)
        poses = _fitted_fk(problem, theta, np.c_[positions, np.zeros_like(positions)])
        if poses is None:
            raise CalibrationError("the level fit's model has no FK poses")  # no start (solve_from_starts)
        return np.r_[theta, poses[:, : problem.dof].ravel()]

    return Start("orientation held level first", make)


def default_starts(problem: JointProblem, initial_poses: np.ndarray | None, max_nfev: int) -> list[Start]:
    """The starts both calibrations try, cheapest first (see the module's docstring)."""
    starts = [] if initial_poses is None else [pose_start(problem, "the commanded poses", initial_poses)]
    starts.append(Start("the nominal model's FK poses from home", lambda: problem.z0))
    starts.append(
        Start(
            "the nominal model's best FK poses",
            lambda: pose_start(problem, "", forward_kinematics(problem.robot, problem.L).pose).make(),
        )
    )
    if problem.dof == 6:
        starts.append(continuation_start(problem, max_nfev))
    return starts


_RESEATS = 3  # rounds of moving poses to a better FK branch and solving again


def reseated(problem: JointProblem, z: np.ndarray) -> np.ndarray | None:
    """z with each pose that sits on a worse FK branch than the fitted model's best moved there, or None.

    At a local minimum one pose or two can sit on another branch of the
    fitted model's FK (a yaw the lengths barely see, 8 degrees off, carrying
    ten times the others' residual). The fitted model's global FK (several
    starts per pose) finds the better branch; a pose whose own residual there
    is lower moves.
    """
    if problem.dof != 6:
        return None
    P, M = problem.layout.total, problem.L.shape[0]
    theta = z[:P]
    best = _fitted_fk(problem, theta)
    if best is None:
        return None
    now, other = _pose_costs(problem, z), _pose_costs(problem, np.r_[theta, best.ravel()])
    if now is None or other is None:
        return None
    better = other < 0.5 * now
    if not np.any(better):
        return None
    poses = np.where(better[:, None], best, z[P:].reshape(M, 6))
    return np.r_[theta, poses.ravel()]


def _fitted_fk(problem: JointProblem, theta: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray | None:
    """The poses (M, 6) by FK of the model theta describes (global, or warm from ``guess``), or None."""
    U, S, delta, _ = _unpack(theta, problem.layout, problem.robot, problem.lasers)
    try:
        model = problem.robot.replace(frame_anchors=U, platform_anchors=S)
        return forward_kinematics(model, problem.L + delta, initial_guess=guess, fallback=guess is None).pose
    except CdprError:  # a model or lengths FK refuses
        return None


def _pose_costs(problem: JointProblem, z: np.ndarray) -> np.ndarray | None:
    """Each pose's squared residual (M,) at z, or None where a laser turned parallel to the plane."""
    M = problem.L.shape[0]
    try:
        return np.sum(problem.residual(z)[: M * problem.rows].reshape(M, -1) ** 2, axis=1)
    except CalibrationError:
        return None


def trimmed(problem: JointProblem, z: np.ndarray, solver_of, max_nfev: int) -> np.ndarray | None:
    """z refitted without the poses carrying the most residual, then every pose by the new model's best FK.

    A pose on a wrong branch pulls the whole fit towards a model under which
    that branch is the best one (so :func:`reseated` cannot see it). Fitted
    without the worst fifth of the poses, the model comes near the truth, and
    its global FK puts those poses back on their branch.
    """
    if problem.dof != 6:
        return None
    P, M = problem.layout.total, problem.L.shape[0]
    per_pose = _pose_costs(problem, z)
    if per_pose is None:
        return None
    keep = per_pose <= np.quantile(per_pose, 1.0 - _TRIM)
    poses = z[P:].reshape(M, 6)
    sub = JointProblem(
        problem.robot, problem.L[keep], problem.s_meas[keep], problem.lasers, (problem.nu, problem.c),
        problem.layout, problem.G, 6, problem.w, poses[keep],
    )  # fmt: skip
    theta = solver_of(sub)(max_nfev, None, np.r_[z[:P], poses[keep].ravel()]).x[:P]
    best = _fitted_fk(problem, theta)
    return None if best is None else np.r_[theta, best.ravel()]


_TRIM = 0.2  # the fraction of the poses left out by :func:`trimmed`


def _solver_of(problem: JointProblem):
    return problem.solve_projected if problem.k == 0 and problem.dof == 6 else problem.solve


def _at_noise(problem: JointProblem, solution: Solution, accept: tuple[float, float]) -> bool:
    if not np.all(np.isfinite(solution.x)):
        return False
    readings, lengths = problem.rms(solution.x)
    return readings <= accept[0] and lengths <= accept[1]


def solve_from_starts(
    problem: JointProblem, starts: Sequence[Start], max_nfev: int, accept: tuple[float, float], progress=None
):
    """Runs the problem from the starts in turn until a fit reaches the noise (``accept``: the RMS readings and
    lengths residuals, m), and keeps the lowest cost: (solution, its start's name, its z0, starts tried).

    When no start reaches the noise, from the best one: poses on a worse FK
    branch move (:func:`reseated`) and the fit is redone without its worst
    poses (:func:`trimmed`), each kept only when it lowers the cost.
    """
    best: tuple[Solution, str, np.ndarray] | None = None
    solver = _solver_of(problem)
    hopeless = _far_from_the_model(problem)
    if hopeless is not None:  # not this robot's data: no start is run (random rows took minutes to fail)
        return hopeless
    tried = 0
    for i, start in enumerate(starts):
        share = (lambda f, i=i: progress((i + f) / len(starts))) if progress else None
        try:
            z0 = start.make()
        except CdprError:  # a start that cannot be made (FK refused the lengths) is no start
            continue
        tried += 1
        solution = solver(max_nfev, share, z0)
        if best is None or (np.isfinite(solution.cost) and not solution.cost >= best[0].cost):
            best = (solution, start.name, z0)
        if _at_noise(problem, best[0], accept):
            return (*best, tried)
    if best is None:
        raise CalibrationError("no start of the calibration could be made from these lengths")
    solution, idle = best[0], 0
    for move in (reseated, trimmed) * _RESEATS:  # from the best start, the moves between branches
        if _at_noise(problem, solution, accept) or idle == 2:  # both moves in a row did nothing: done
            break
        z = reseated(problem, solution.x) if move is reseated else trimmed(problem, solution.x, _solver_of, max_nfev)
        again = None if z is None else solver(max_nfev, None, z)
        # A move that finds the branch cuts the cost by orders of magnitude; one that shaves it is idle.
        idle = 0 if again is not None and again.cost < 0.5 * solution.cost else idle + 1
        if again is not None and again.cost < solution.cost:
            solution = again
    best = (solution, best[1], best[2])
    return (*best, tried)


GIVE_UP_FRACTION = 0.05
"""The data are not this robot's when the nominal model's FK poses leave length residuals with an RMS above
this fraction of the frame's diagonal: anchor errors are millimetres, not a twentieth of the frame (the
seed's 44 mm). Random rows leave a tenth of a metre and more."""


def _far_from_the_model(problem: JointProblem):
    """(the start, its name, z0, 0 starts tried) when the rows are far from any pose of the nominal model
    (:data:`GIVE_UP_FRACTION`), else None: the fit gives up at once, with ``fit_ok`` False."""
    z0 = problem.z0
    _, lengths = problem.rms(z0)  # the readings' start depends on the rig's own start, not on the data
    lo, hi = problem.robot.frame_box
    limit = GIVE_UP_FRACTION * float(np.linalg.norm(hi - lo))
    if np.isfinite(lengths) and lengths <= limit:
        return None
    cost = float(0.5 * np.sum(problem.residual(z0) ** 2))
    return Solution(z0, 0, cost, False), f"the data are far from the model (RMS above {limit:.3g} m)", z0, 0


def solve_and_report(
    problem: JointProblem, nominal, layout, lasers, max_nfev, accept, progress, starts: Sequence[Start]
) -> CalibrationResult:
    """Solves from ``starts`` and reports; ``accept`` = (readings, lengths) RMS up to which the fit is used (m)."""
    solution, start, z0, tried = solve_from_starts(problem, starts, max_nfev, accept, progress)
    theta = solution.x[: layout.total]
    r_after, r_before = problem.residual(solution.x), problem.residual(z0)
    measured = slice(0, r_after.size - problem.G.shape[0])
    result = _result(
        nominal,
        layout,
        theta,
        int(solution.nfev),
        r_after[measured],
        r_before[measured],
        problem.reduced_jacobian(solution.x),
        problem.G.shape[0],
        problem.L.shape[0],
        lasers,
    )
    readings, lengths = problem.rms(solution.x)
    finite = bool(np.all(np.isfinite(solution.x)))
    fit_ok = finite and readings <= accept[0] and lengths <= accept[1] and result.report.identifiable
    return dataclasses.replace(
        result,
        fit_ok=bool(fit_ok),
        readings_rms=readings,
        lengths_rms=lengths,
        start=start,
        starts_tried=tried,
    )


def check_noise(
    reading_noise: float, length_noise: float, length_weight: float | None, accept_rms: float | None
) -> tuple[float, tuple[float, float]]:
    """The length residuals' weight and the RMS residuals (readings, lengths) a usable fit stays within (m).

    The weight is ``length_weight``, or reading_noise / length_noise; the
    bounds ``accept_rms`` for both when given, else :data:`ACCEPT_FACTOR` times
    each sensor's noise.
    """
    for name, value in (("reading_noise", reading_noise), ("length_noise", length_noise)):
        if not (isinstance(value, int | float) and math.isfinite(value) and 0 < value <= 1):
            raise CalibrationError(f"{name}: expected a standard deviation in (0, 1] m, got {value!r}")
    for name, given in (("length_weight", length_weight), ("accept_rms", accept_rms)):
        if given is not None and not (isinstance(given, int | float) and math.isfinite(given) and given > 0):
            raise CalibrationError(f"{name}: expected a positive number, got {given!r}")
    weight = reading_noise / length_noise if length_weight is None else float(length_weight)
    if accept_rms is not None:
        return weight, (float(accept_rms), float(accept_rms))
    return weight, (ACCEPT_FACTOR * reading_noise, ACCEPT_FACTOR * length_noise)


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
