"""The cable-control loop designed from the robot's own model: linearisation, sampled loop, gains, step.

No Diagram here: the platform is one rigid body and the winches are the
compiled kernels of :mod:`cdpr_drake.cables.winch_law`, so the plant linearises in
numpy (central differences of the exact nonlinear model, at a static pose).

State (m = 12 + 2n): xi = [dp_WPo; dphi_WP; theta; v_WPo; w_WP; theta_dot], the
platform's position and rotation-vector perturbation in W, the spool angles,
and their rates. The station integrates it the way :func:`discretize` does:
every cable step h the cables' force is evaluated once and held (explicit
coupling), then velocities and positions step by semi-explicit Euler; the
motor drivers latch the torque every control period T = N h from the encoder
sample of the previous period (one sample of delay), and the encoders'
speed is a first-order low-pass of the count difference.

The controllers analysed here are linear in the encoder signals:
``u = -Kp theta_m - Kd omega_f + Ki z`` with (n, n) gain matrices, z the
integral of the angle error. The paper's cable-space PID has diagonal gains
(:class:`PidGains`); the task-space computed-torque controller, linearised,
has full ones (:func:`computed_torque_gains`).

Targets (:data:`PLATFORM_DAMPING`, :data:`OTHER_DAMPING`, :data:`GAIN_MARGIN`):
at every checked pose, the platform's six slowest modes (the slowest of the
modes whose kinetic energy is mostly the platform's) have damping ratio >= 0.2,
every other mode >= 0.05, and the loop stays stable with every gain doubled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix

from cdpr_drake.cables.winch_law import WinchModel, evaluate, spool_acceleration, unstretched_length
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.kinematics.loop_closure import home_lengths, inverse_kinematics, jacobian
from cdpr_drake.kinematics.pose import rotation_matrices
from cdpr_drake.model.robot import GRAVITY_W, CableRobot
from cdpr_drake.statics.tensions import tension_distribution

PLATFORM_DAMPING = 0.2
"""The least damping ratio of the six platform modes."""
OTHER_DAMPING = 0.05
"""The least damping ratio of every other closed-loop mode."""
GAIN_MARGIN = 2.0
"""The factor on every gain the loop must stay stable at."""
REFUSE_MARGIN = 1.5
"""A loop whose gain margin is below this (or that is unstable) is refused before a run."""
STEP_MARGIN = 1.25
"""The automatic cable step is the largest stable one divided by this (omega h <= 1.6 for the fastest mode;
semi-explicit Euler turns unstable at 2)."""


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """R_WP (3, 3) of roll-pitch-yaw angles (3,) (:func:`cdpr_drake.kinematics.pose.rotation_matrices`)."""
    return rotation_matrices(np.asarray(rpy, float))


def platform_mass_matrix(robot: CableRobot, R_WP: np.ndarray, payload_mass: float = 0.0) -> np.ndarray:
    """(6, 6) the platform's mass matrix about Po in W, on [a_WPo; alpha_WP] -> [f; tau_Po]."""
    m = robot.mass + payload_mass
    c = R_WP @ robot.p_PoPcm_P * (robot.mass / m)
    C = _skew(c)
    out = np.zeros((6, 6))
    out[0, 0] = out[1, 1] = out[2, 2] = m
    out[:3, 3:] = -m * C
    out[3:, :3] = m * C
    out[3:, 3:] = R_WP @ robot.I_PPcm_P @ R_WP.T + m * (C.T @ C)
    return out


@dataclass(frozen=True)
class LinearPlant:
    """The plant linearised at a static pose.

    Attributes:
        pose: (6,) the pose [x, y, z, roll, pitch, yaw] (m, rad).
        A: (m, m), B: (m, n): d xi / dt = A xi + B u, xi as in the module docstring, u the motor torques (N m).
        mass_matrix: (6, 6) the platform's about Po in W, on [a_WPo; alpha_WP].
        inertia: (n,) the spools' J (kg m^2).
        tensions: (n,) the equilibrium tensions (N); theta: (n,) the equilibrium spool angles (rad).
        jacobian: (n, 6) l_dot = J [v; w] at the pose, what the cable lengths see of a platform motion.
        length_scale: the platform's size (m, its farthest anchor from Po), rotations' lever in comparing
            them with translations.
    """

    pose: np.ndarray
    A: np.ndarray
    B: np.ndarray
    mass_matrix: np.ndarray
    inertia: np.ndarray
    tensions: np.ndarray
    theta: np.ndarray
    jacobian: np.ndarray | None = None
    length_scale: float = 1.0

    @property
    def n(self) -> int:
        return self.B.shape[1]


def linearize(robot: CableRobot, pose: np.ndarray, ea_scale: float = 1.0, tensions: np.ndarray | None = None):
    """The :class:`LinearPlant` of ``robot`` at ``pose`` (6,), its cables' EA times ``ea_scale``.

    The equilibrium: the spools where ``tensions`` (n,) (default: the
    tension distribution's, the feed-forward's) hold the platform, at rest.
    Coulomb friction is left out (it is not smooth at rest); viscous friction
    and the cables' damping are in.
    """
    pose = np.asarray(pose, float)
    n = robot.n_cables
    L_ref = home_lengths(robot)
    model = WinchModel.from_robot(robot, L_ref, ea_scale=ea_scale, coulomb=False)
    f = tension_distribution(robot, pose, method="qp").tensions if tensions is None else np.asarray(tensions, float)
    l = inverse_kinematics(robot, pose)
    theta0 = (L_ref - unstretched_length(l, f, model.EA)) / model.rho
    u0 = model.rho * f
    R0 = rpy_matrix(pose[3:])
    m = robot.mass
    g = m * GRAVITY_W
    I_cm = R0 @ robot.I_PPcm_P @ R0.T

    def mass_matrix(c: np.ndarray, I: np.ndarray) -> np.ndarray:
        C = _skew(c)
        return np.block([[m * np.eye(3), -m * C], [m * C, I + m * (C.T @ C)]])

    M0 = mass_matrix(R0 @ robot.p_PoPcm_P, I_cm)
    theta_ddot = np.empty(n)

    def xdot(xi: np.ndarray, u: np.ndarray) -> np.ndarray:
        dp, dphi, theta = xi[:3], xi[3:6], xi[6 : 6 + n]
        v, w, theta_dot = xi[6 + n : 9 + n], xi[9 + n : 12 + n], xi[12 + n :]
        angle = float(np.linalg.norm(dphi))
        R_WP = RotationMatrix(AngleAxis(angle, dphi / angle)) if angle > 0 else RotationMatrix()
        R_WP = R_WP @ RotationMatrix(R0)
        R = R_WP.matrix()
        q = R_WP.ToQuaternion()
        x_P = np.r_[q.w(), q.x(), q.y(), q.z(), pose[:3] + dp, w, v]
        spool = np.r_[theta, theta_dot]
        T, F_P, _ = evaluate(model, x_P, spool)  # F_P = [tau_Po_W; f_Po_W]
        c = R @ robot.p_PoPcm_P
        I = R @ robot.I_PPcm_P @ R.T
        wwc = np.cross(w, np.cross(w, c))
        force = F_P[3:] + g - m * wwc
        torque = F_P[:3] + np.cross(c, g) - np.cross(w, I @ w) - m * np.cross(c, wwc)
        acc = np.linalg.solve(mass_matrix(c, I), np.r_[force, torque])
        spool_acceleration(model, spool, u, T, theta_ddot)
        return np.r_[v, w, theta_dot, acc, theta_ddot]

    size = 12 + 2 * n
    xi0 = np.zeros(size)
    xi0[6 : 6 + n] = theta0
    A = np.empty((size, size))
    B = np.empty((size, n))
    scale = max(float(np.max(robot.frame_box[1] - robot.frame_box[0])), 1e-3)
    for j in range(size):
        e = np.zeros(size)
        e[j] = 1e-7 * (scale if j < 3 or 6 + n <= j < 9 + n else 1.0)
        A[:, j] = (xdot(xi0 + e, u0) - xdot(xi0 - e, u0)) / (2 * e[j])
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1e-3 * float(robot.torque_max[j])
        B[:, j] = (xdot(xi0, u0 + e) - xdot(xi0, u0 - e)) / (2 * e[j])
    lever = max(float(np.max(np.linalg.norm(robot.platform_anchors, axis=1))), 1e-3)
    J = jacobian(robot, pose)
    return LinearPlant(pose, A, B, M0, np.asarray(robot.rotor_inertia, float).copy(), f, theta0, J, lever)


def locked_stiffness_eigenvalues(plant: LinearPlant) -> np.ndarray:
    """(6,) the eigenvalues of -d(platform acceleration)/d(platform pose) with the spools locked (1/s^2).

    All positive: the cables' elastic and geometric stiffness hold the
    platform in a stable equilibrium (the squares of its natural frequencies
    on locked winches); one negative: the pose is an unstable equilibrium,
    the platform turns or drifts away even from a perfectly held winch, at a
    rate sqrt(-lambda), in a direction the cables barely see.
    """
    n = plant.n
    half = 6 + n
    return np.sort(np.linalg.eigvals(-plant.A[half : half + 6, :6]).real)


def discretize(plant: LinearPlant, time_step: float, control_period: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma): the station's map over one control period, N = T / h cable steps of semi-explicit Euler.

    Each step: v+ = v + h (K q + D v + B u), q+ = q + h v+ (the force held over the step).
    """
    A, B = plant.A, plant.B
    half = A.shape[0] // 2
    K, D, Bv = A[half:, :half], A[half:, half:], B[half:]
    h = float(time_step)
    I = np.eye(half)
    Phi = np.block([[I + h * h * K, h * I + h * h * D], [h * K, I + h * D]])
    Gamma = np.r_[h * h * Bv, h * Bv]
    steps = max(1, int(round(control_period / time_step)))
    Phi_N, Gamma_N = np.eye(2 * half), np.zeros_like(Gamma)
    for _ in range(steps):
        Gamma_N = Phi @ Gamma_N + Gamma
        Phi_N = Phi @ Phi_N
    return Phi_N, Gamma_N


@dataclass(frozen=True)
class LoopGains:
    """A linear controller on the encoders: u = -kp theta_m - kd omega_f + ki z, each (n, n)."""

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray

    def scaled(self, factor: float) -> LoopGains:
        return LoopGains(self.kp * factor, self.ki * factor, self.kd * factor)


@dataclass(frozen=True)
class PidGains:
    """The cable-space PID's gains, one per cable: kp (N m/rad), ki (N m/(rad s)), kd (N m s/rad), each (n,)."""

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray

    def loop(self) -> LoopGains:
        return LoopGains(np.diag(self.kp), np.diag(self.ki), np.diag(self.kd))


def closed_loop(Phi, Gamma, gains: LoopGains, control_period: float, velocity_filter_hz: float) -> np.ndarray:
    """The closed-loop map on [xi; theta_m; omega_f; z] over one control period.

    The integral z has one state per direction Ki acts in (Ki's rank): an
    integral that feeds nothing back is no mode of the loop.
    """
    m, n = Gamma.shape
    h = control_period
    alpha = math.exp(-2 * math.pi * velocity_filter_hz * h)
    g = (1 - alpha) / h
    U, sv, Vt = np.linalg.svd(gains.ki)
    r = int(np.sum(sv > 1e-12 * max(float(sv.max(initial=0.0)), 1e-300)))
    ki_out, ki_in = U[:, :r] * sv[:r], Vt[:r]  # u += ki_out z, z+ = z - h ki_in theta_m
    C = np.zeros((n, m))
    C[:, 6 : 6 + n] = np.eye(n)
    size = m + 2 * n + r
    M = np.zeros((size, size))
    sx, sm, sw, sz = slice(0, m), slice(m, m + n), slice(m + n, m + 2 * n), slice(m + 2 * n, size)
    M[sx, sx] = Phi
    M[sx, sm] = -Gamma @ gains.kp
    M[sx, sw] = -Gamma @ gains.kd
    M[sx, sz] = Gamma @ ki_out
    M[sm, sx] = C
    M[sw, sx] = g * C
    M[sw, sm] = -g * np.eye(n)
    M[sw, sw] = alpha * np.eye(n)
    M[sz, sm] = -h * ki_in
    M[sz, sz] = np.eye(r)
    return M


@dataclass(frozen=True)
class Mode:
    """One closed-loop mode: natural frequency (Hz), damping ratio and the platform's share of its kinetic energy."""

    hz: float
    damping: float
    platform_share: float
    motion: str = ""
    seen: float = float("nan")

    def words(self) -> str:
        """What moves in it and how much the cable lengths see of that (for a platform mode)."""
        if not self.motion:
            return ""
        if self.motion == "the spools":
            return "mostly the spools"
        return f"mostly {self.motion}, which the cable lengths see at {100 * self.seen:.2g} % of their most"


@dataclass(frozen=True)
class LoopReport:
    """The sampled loop at one pose.

    Attributes:
        pose: (6,).
        spectral_radius: of the closed-loop map (< 1: stable).
        gain_margin: the factor on every gain at which the loop turns unstable (>= 1e4 reported as 1e4);
            below 1 for an unstable loop (the factor that would stabilise it, 0 if none).
        platform_modes, other_modes: the modes (:class:`Mode`), the six that move the platform most and the rest.
        ok: every target of the module docstring met.
    """

    pose: np.ndarray
    spectral_radius: float
    gain_margin: float
    platform_modes: tuple[Mode, ...]
    other_modes: tuple[Mode, ...]

    @property
    def platform_damping(self) -> float:
        return min((mode.damping for mode in self.platform_modes), default=1.0)

    @property
    def other_damping(self) -> float:
        return min((mode.damping for mode in self.other_modes), default=1.0)

    @property
    def least_damped(self) -> Mode:
        return min(self.platform_modes + self.other_modes, key=lambda mode: mode.damping)

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    @property
    def ok(self) -> bool:
        return (
            self.stable
            and self.gain_margin >= GAIN_MARGIN
            and self.platform_damping >= PLATFORM_DAMPING
            and self.other_damping >= OTHER_DAMPING
        )

    def describe(self) -> str:
        mode = self.least_damped
        return (
            f"pose [{', '.join(f'{v:.4g}' for v in self.pose)}]: spectral radius {self.spectral_radius:.5f}, "
            f"gain margin {self.gain_margin:.2f}, platform modes damped >= {self.platform_damping:.3f}, "
            f"others >= {self.other_damping:.3f}; least damped {mode.hz:.1f} Hz at {mode.damping:.3f}"
            + (f" ({mode.words()})" if mode.words() else "")
        )


def _modes(M: np.ndarray, plant: LinearPlant, period: float) -> tuple[tuple[Mode, ...], tuple[Mode, ...]]:
    eig, vec = np.linalg.eig(M)
    n = plant.n
    half = 6 + n
    modes = []
    for k in range(eig.size):
        z = eig[k]
        if z.imag < -1e-12:
            continue  # one of each conjugate pair
        if abs(z) < 1e-300:
            hz, zeta = float("inf"), 1.0
        else:
            s = np.log(z + 0j) / period
            hz = abs(s) / (2 * np.pi)
            zeta = float(-s.real / abs(s)) if abs(s) > 0 else 0.0
        v = vec[:, k]
        vel = v[half : 2 * half]
        e_platform = float(np.real(np.conj(vel[:6]) @ plant.mass_matrix @ vel[:6]))
        e_spools = float(np.sum(plant.inertia * np.abs(vel[6:]) ** 2))
        share = e_platform / (e_platform + e_spools) if e_platform + e_spools > 0 else 0.0
        motion, seen = _motion(plant, v[:6]) if share >= 0.5 else ("the spools", float("nan"))
        modes.append(Mode(float(hz), min(zeta, 1.0), share, motion, seen))
    # The platform's modes: the six slowest of those whose kinetic energy is mostly the platform's
    # (topped up with the next most platform-like where fewer than six are).
    modes.sort(key=lambda mode: mode.hz)
    platform = [mode for mode in modes if mode.platform_share >= 0.5][:6]
    if len(platform) < 6:
        rest = sorted((mode for mode in modes if mode not in platform), key=lambda mode: -mode.platform_share)
        platform += rest[: 6 - len(platform)]
    other = [mode for mode in modes if mode not in platform]
    return tuple(sorted(platform, key=lambda mode: mode.hz)), tuple(other)


_AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def _motion(plant: LinearPlant, q: np.ndarray) -> tuple[str, float]:
    """(the platform's dominant motion in the mode's shape ``q`` (6,; [dp; dphi], complex), the fraction
    of the cable-length change the most visible motion of that size would make), rotations weighed by
    the platform's size."""
    if plant.jacobian is None:
        return "", float("nan")
    scale = np.r_[np.ones(3), np.full(3, plant.length_scale)]
    shape = np.abs(q) * scale
    if not np.any(shape > 0):
        return "", float("nan")
    J = plant.jacobian / scale  # on [dp; L dphi]
    top = float(np.linalg.norm(J, 2))
    seen = float(np.linalg.norm(J @ (q * scale)) / (top * np.linalg.norm(q * scale))) if top > 0 else 0.0
    return _AXES[int(np.argmax(shape))], seen


def _radius(Phi, Gamma, gains: LoopGains, config) -> float:
    M = closed_loop(Phi, Gamma, gains, config.control_period, config.encoders.velocity_filter_hz)
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _gain_margin(Phi, Gamma, gains: LoopGains, config, rho: float) -> float:
    def stable(factor: float) -> bool:
        return _radius(Phi, Gamma, gains.scaled(factor), config) < 1.0

    if rho < 1.0:
        lo, hi = 1.0, 2.0
        while stable(hi):
            lo, hi = hi, hi * 2
            if hi > 1e4:
                return 1e4
    else:
        lo, hi = 0.0, 1.0
        if not stable(1e-6):
            return 0.0
        lo = 1e-6
    for _ in range(30):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def analyse(plant: LinearPlant, gains: LoopGains, config, margin: bool = True) -> LoopReport:
    """The :class:`LoopReport` of ``gains`` on ``plant`` with the settings' periods and filter."""
    Phi, Gamma = discretize(plant, config.time_step, config.control_period)
    M = closed_loop(Phi, Gamma, gains, config.control_period, config.encoders.velocity_filter_hz)
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    platform, other = _modes(M, plant, config.control_period)
    gm = _gain_margin(Phi, Gamma, gains, config, rho) if margin else float("nan")
    return LoopReport(plant.pose, rho, gm, platform, other)


# ------------------------------------------------------------------ design
def reflected_masses(robot: CableRobot) -> np.ndarray:
    """(n,) each cable's share of the moving mass (kg): its winch's J / rho^2 plus the platform's mass over n."""
    return robot.rotor_inertia / robot.spool_radius**2 + robot.mass / robot.n_cables


def pid_gains(robot: CableRobot, bandwidth: float, damping: float, integral_ratio: float = 0.25) -> PidGains:
    """Per-cable PID gains of a servo of ``bandwidth`` (rad/s) and ``damping`` on each cable's moving mass.

    kp_i = rho_i^2 m_i w^2, kd_i = 2 zeta rho_i^2 m_i w, ki_i = kp_i w ``integral_ratio``
    (m_i from :func:`reflected_masses`): every cable gets the same servo
    stiffness and damping per unit of moving mass, whatever its drum.
    """
    k = robot.spool_radius**2 * reflected_masses(robot)
    kp = k * bandwidth**2
    return PidGains(kp, kp * bandwidth * integral_ratio, 2.0 * damping * k * bandwidth)


@dataclass(frozen=True)
class PidDesign:
    """What :func:`design_pid` chose: the gains, the servo's bandwidth (rad/s) and damping, the reports per pose."""

    gains: PidGains
    bandwidth: float
    damping: float
    reports: tuple[LoopReport, ...]
    met: bool = field(default=False)


DESIGN_DAMPINGS = (0.7, 1.0, 1.5, 2.2, 3.3, 5.0, 7.5, 11.0, 16.0, 24.0)
"""The servo damping ratios :func:`design_pid` tries."""


def loop_metrics(plant: LinearPlant, system, gains: LoopGains, config) -> tuple[bool, float, float]:
    """(stable with every gain doubled, least platform damping, least other damping) of one candidate."""
    Phi, Gamma = system
    M = closed_loop(Phi, Gamma, gains, config.control_period, config.encoders.velocity_filter_hz)
    if float(np.max(np.abs(np.linalg.eigvals(M)))) >= 1.0:
        return False, 0.0, 0.0
    margin_ok = _radius(Phi, Gamma, gains.scaled(GAIN_MARGIN), config) < 1.0
    platform, other = _modes(M, plant, config.control_period)
    return (
        margin_ok,
        min((m.damping for m in platform), default=1.0),
        min((m.damping for m in other), default=1.0),
    )


def design_pid(robot: CableRobot, config, poses: np.ndarray, tensions: np.ndarray | None = None) -> PidDesign:
    """Per-cable PID gains that meet the targets at every pose of ``poses`` (K, 6), as stiff as allowed.

    A search over the servo's bandwidth w (from 0.5 Hz up to a tenth of the
    control rate) and damping ratio (:data:`DESIGN_DAMPINGS`) of
    :func:`pid_gains`: the stiffest servo (largest w) whose sampled closed
    loop keeps its gain margin and meets the damping targets at every pose.
    Where no servo meets them (a mode the cables barely see, such as the
    straight seed robot's yaw, which no cable-length controller can damp, or
    a platform ringing on stiff cables above the loop's bandwidth, damped
    only by the cables themselves), the stiffest servo that keeps the gain
    margin at every pose, with the damping ratio that damps its modes best
    (damping a mode no candidate can damp would cost the stiffness that
    tracking needs); ``met`` is then False and the reports say by how much.
    """
    plants = linear_plants(robot, poses, 1.0 + config.plant.ea_error, tensions)
    systems = [discretize(p, config.time_step, config.control_period) for p in plants]
    top = 0.2 * math.pi / config.control_period
    candidates = [(float(w), zeta) for w in np.geomspace(math.pi, top, 28)[::-1] for zeta in DESIGN_DAMPINGS]
    first = [loop_metrics(plants[0], systems[0], pid_gains(robot, w, z).loop(), config) for w, z in candidates]

    def everywhere(w: float, zeta: float, full: bool) -> bool:
        gains = pid_gains(robot, w, zeta).loop()
        for plant, system in zip(plants[1:], systems[1:], strict=True):
            ok, d_p, d_o = loop_metrics(plant, system, gains, config)
            if not ok or (full and (d_p < PLATFORM_DAMPING or d_o < OTHER_DAMPING)):
                return False
        return True

    chosen = None
    for (w, zeta), (ok, d_p, d_o) in zip(candidates, first, strict=True):  # the stiffest that meets every target
        if ok and d_p >= PLATFORM_DAMPING and d_o >= OTHER_DAMPING and everywhere(w, zeta, True):
            chosen = (w, zeta)
            break
    if chosen is None:  # the targets are out of reach: the stiffest servo that keeps the margin, best damped
        by_w: dict[float, list[tuple[float, float]]] = {}
        for (w, zeta), (ok, d_p, d_o) in zip(candidates, first, strict=True):
            if ok:
                by_w.setdefault(w, []).append((min(d_p / PLATFORM_DAMPING, d_o / OTHER_DAMPING), zeta))
        for w in sorted(by_w, reverse=True):
            zeta = max(by_w[w])[1]
            if everywhere(w, zeta, False):
                chosen = (w, zeta)
                break
    if chosen is None:  # nothing keeps the margin: the candidate with the smallest spectral radius
        radii = [_radius(*systems[0], pid_gains(robot, w, z).loop(), config) for w, z in candidates]
        chosen = candidates[int(np.argmin(radii))]
    w, zeta = chosen
    gains = pid_gains(robot, w, zeta)
    reports = tuple(analyse(p, gains.loop(), config) for p in plants)
    return PidDesign(gains, w, zeta, reports, all(r.ok for r in reports))


def check_loop(
    robot: CableRobot, config, gains: LoopGains, poses: np.ndarray, tensions: np.ndarray | None = None
) -> tuple[LoopReport, ...]:
    """The :class:`LoopReport` of ``gains`` at every pose of ``poses`` (K, 6) (with ``tensions`` (K, n))."""
    return tuple(analyse(p, gains, config) for p in linear_plants(robot, poses, 1.0 + config.plant.ea_error, tensions))


def linear_plants(
    robot: CableRobot, poses: np.ndarray, ea_scale: float = 1.0, tensions: np.ndarray | None = None
) -> list[LinearPlant]:
    """:func:`linearize` at every pose of ``poses`` (K, 6), each with its row of ``tensions`` (K, n) if given."""
    poses = np.atleast_2d(np.asarray(poses, float))
    rows = [None] * poses.shape[0] if tensions is None else list(np.atleast_2d(tensions))
    return [linearize(robot, pose, ea_scale, f) for pose, f in zip(poses, rows, strict=True)]


def largest_stable_step(
    robot: CableRobot, poses: np.ndarray, ea_scale: float = 1.0, tensions: np.ndarray | None = None
) -> float:
    """The largest cable step h (s) at which the station's explicit scheme keeps the open-loop plant stable.

    The spectral radius of one step's map (:func:`discretize` with N = 1)
    must not exceed 1 + 2 sigma h, sigma the growth rate of the continuous
    plant's fastest-growing mode (0 where every mode decays; the free spools'
    rigid modes sit at 1, and a platform held by constant tensions can drift
    away slowly), at any pose of ``poses`` (K, 6); bisection in log h between
    1 us and 1 s.
    """
    plants = linear_plants(robot, poses, ea_scale, tensions)
    if not all(np.all(np.isfinite(p.A)) for p in plants):
        return 0.0  # a model no step can integrate (its fields are at the edges of float arithmetic)
    growth = [max(float(np.max(np.linalg.eigvals(p.A).real)), 0.0) for p in plants]

    def stable(h: float) -> bool:
        for plant, sigma in zip(plants, growth, strict=True):
            Phi, _ = discretize(plant, h, h)
            if not np.all(np.isfinite(Phi)):
                return False
            if float(np.max(np.abs(np.linalg.eigvals(Phi)))) > 1.0 + 2.0 * sigma * h + 1e-7:
                return False
        return True

    lo, hi = 1e-6, 1.0
    if stable(hi):
        return hi
    if not stable(lo):
        return 0.0
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def auto_time_step(control_period: float, stable_step: float) -> float:
    """The cable step the station uses when ``time_step`` is "auto": the largest stable step over
    :data:`STEP_MARGIN`, made a whole fraction of the control period."""
    if stable_step <= 0:
        raise ConfigError("time_step: no cable step keeps this robot's cables and spools stable")
    target = stable_step / STEP_MARGIN
    return control_period / max(1, math.ceil(control_period / target - 1e-9))


__all__ = [
    "GAIN_MARGIN",
    "OTHER_DAMPING",
    "PLATFORM_DAMPING",
    "REFUSE_MARGIN",
    "LinearPlant",
    "LoopGains",
    "LoopReport",
    "Mode",
    "PidDesign",
    "PidGains",
    "analyse",
    "auto_time_step",
    "check_loop",
    "closed_loop",
    "design_pid",
    "discretize",
    "largest_stable_step",
    "linear_plants",
    "locked_stiffness_eigenvalues",
    "loop_metrics",
    "rpy_matrix",
    "linearize",
    "pid_gains",
    "platform_mass_matrix",
    "reflected_masses",
]
