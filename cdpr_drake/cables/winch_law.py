"""Elastic, unilateral cables, the winches that pay them out, and their encoders (no Diagram here).

Cable i is a spring-damper that can only pull:

    T_i = max(0, EA_i / l0_i (l_i - l0_i) + c_i / l0_i (l_dot_i - l0_dot_i)),

with l_i the geometric length (frame to platform, from the platform pose by
the kinematics), l0_i = L_ref_i - rho_i theta_i the unstretched length paid
out by spool i (theta_i > 0 reels cable in), EA the axial stiffness and c the
damping per unit length (N s). The damper acts on the stretch rate, so a cable
moving with its spool adds no force; a slack cable (l_i <= l0_i) gives exactly 0.

The stretch contract. At rest the law reads f = EA (l - l0) / l0, exactly:

  * :func:`stretched_length` l = l0 (1 + f / EA), the plant's length of a
    cable of unstretched length l0 under tension f;
  * :func:`unstretched_length` l0 = l / (1 + f / EA), its exact inverse;

and the controller's nominal model, first order in f / EA (the two differ by
l (f / EA)^2, 0.1 um on the seed robot):

  * :func:`nominal_unstretched_length` l0 = l (1 - f / EA), what the IK pays out.

Every use in the package calls one of these three and so says which it means.

Winch i: a drum of radius rho_i on a rotor of inertia J_i,

    J_i theta_ddot_i = tau_i - rho_i T_i - b_i theta_dot_i - tau_c_i tanh(theta_dot_i / omega_eps),

stepped by semi-implicit Euler (:func:`spool_step`). Its incremental encoder
quantises theta to 2 pi / counts and low-passes the count difference
(:func:`encoder_sample`).

States: the platform's x_P = [q_WP (w, x, y, z); p_WPo; w_WP; v_WPo] (13, in W:
Drake's free-body layout), the spools' [theta; theta_dot] (2n). The cables'
force on the platform is F_P = [tau_Po_W; f_Po_W] (6), about Po, in W.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from cdpr_drake.cables.catenary import CatenaryResult, catenary_solve, elastic_catenary
from cdpr_drake.kinematics._kernels import cable_geometry, ik_with_rates
from cdpr_drake.model.robot import CableRobot

_JIT = dict(cache=True, nogil=True, error_model="numpy")
PLATFORM_STATE_SIZE = 13  # [q_WP (4); p_WPo (3); w_WP (3); v_WPo (3)]
COULOMB_SMOOTHING_SPEED = 0.05
"""rad/s: the spools' Coulomb friction is tau_c tanh(theta_dot / this) (a smooth sign)."""


@njit(**_JIT)
def stretched_length(l0, f, EA):
    """The plant's exact law: the length (m) of a cable of unstretched length l0 (m) under f (N)."""
    return l0 * (1.0 + f / EA)


@njit(**_JIT)
def unstretched_length(l, f, EA):
    """The exact inverse of :func:`stretched_length`: l0 (m) of a cable of length l (m) under f (N)."""
    return l / (1.0 + f / EA)


@njit(**_JIT)
def nominal_unstretched_length(l, f, EA):
    """The controller's nominal model, first order in f / EA: l0 = l (1 - f / EA) (m)."""
    return l * (1.0 - f / EA)


class WinchModel(NamedTuple):
    """Everything the cable and winch kernels need, as contiguous arrays (n,) unless noted.

    A NamedTuple, so the compiled kernels take it as one argument.
    """

    U: np.ndarray  # (n, 3) p_WUi (m)
    S: np.ndarray  # (n, 3) p_PoSi_P (m)
    r: np.ndarray  # pulley radii (m)
    k: np.ndarray  # (n, 3) pulley axes in W
    L_ref: np.ndarray  # unstretched length at theta = 0 (m)
    rho: np.ndarray  # drum radius (m)
    EA: np.ndarray  # axial stiffness (N)
    damping: np.ndarray  # c l0 (N s)
    inertia: np.ndarray  # rotor and drum inertia J (kg m^2)
    viscous: np.ndarray  # b (N m s/rad)
    coulomb: np.ndarray  # tau_c (N m)
    weight: np.ndarray  # the cable's weight per unstretched metre w (N/m), for the catenary law
    omega_eps: float  # smoothing speed of the Coulomb friction (rad/s)

    @staticmethod
    def from_robot(
        robot: CableRobot,
        L_ref: np.ndarray,
        ea_scale: float = 1.0,
        coulomb: bool = True,
        omega_eps: float = COULOMB_SMOOTHING_SPEED,
    ) -> WinchModel:
        """The winches of ``robot`` (optionally with its EA scaled, as the 'real' plant's)."""

        def c(a):
            return np.ascontiguousarray(a, dtype=float)

        n = robot.n_cables
        return WinchModel(
            *robot.geometry.arrays,
            c(L_ref),
            c(robot.spool_radius),
            c(robot.cable_EA * ea_scale),
            c(robot.cable_damping),
            c(robot.rotor_inertia),
            c(robot.spool_viscous_friction),
            c(robot.spool_coulomb_friction if coulomb else np.zeros(n)),
            c(robot.cable_weight),
            float(omega_eps),
        )

    @property
    def n(self) -> int:
        return self.U.shape[0]


PACKED_COLUMNS = 18
"""Columns of a packed winch model (n, 18): U (3), S (3), r, k (3), L_ref, rho, EA, damping, inertia,
viscous, coulomb, weight (:func:`pack`)."""


def pack(model: WinchModel) -> np.ndarray:
    """The model's arrays as one contiguous (n, :data:`PACKED_COLUMNS`) array: what the compiled ticks take
    from Python (a NamedTuple of arrays costs about 7 us a call to pass, one array well under 1 us)."""
    m = model
    return np.ascontiguousarray(
        np.column_stack(
            [m.U, m.S, m.r, m.k, m.L_ref, m.rho, m.EA, m.damping, m.inertia, m.viscous, m.coulomb, m.weight]
        ),
        dtype=float,
    )


@njit(**_JIT)
def unpack(P, omega_eps, ea_scale):
    """The :class:`WinchModel` of a packed model P (views of it), its EA scaled by ``ea_scale`` (n,)."""
    return WinchModel(
        P[:, 0:3], P[:, 3:6], P[:, 6], P[:, 7:10], P[:, 10], P[:, 11], P[:, 12] * ea_scale, P[:, 13], P[:, 14],
        P[:, 15], P[:, 16], P[:, 17], omega_eps,
    )  # fmt: skip


@njit(**_JIT)
def rotation_from_quaternion(qw, qx, qy, qz, R):
    """R (3, 3) of the quaternion (w, x, y, z), normalised on the way."""
    s = 1.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    R[0, 0] = 1 - 2 * s * (qy * qy + qz * qz)
    R[0, 1] = 2 * s * (qx * qy - qz * qw)
    R[0, 2] = 2 * s * (qx * qz + qy * qw)
    R[1, 0] = 2 * s * (qx * qy + qz * qw)
    R[1, 1] = 1 - 2 * s * (qx * qx + qz * qz)
    R[1, 2] = 2 * s * (qy * qz - qx * qw)
    R[2, 0] = 2 * s * (qx * qz - qy * qw)
    R[2, 1] = 2 * s * (qy * qz + qx * qw)
    R[2, 2] = 1 - 2 * s * (qx * qx + qy * qy)


@njit(**_JIT)
def cable_tensions(m, x_P, spool, intact, tensions, F_P):
    """Tensions (n,) and their force F_P (6,) on the platform; returns the number of slack cables.

    Args:
        m: the :class:`WinchModel`.
        x_P: (13,) platform state; spool: (2n,) [theta; theta_dot].
        intact: (n,) 1.0 for a working cable, 0.0 for a broken one.
    """
    n = m.U.shape[0]
    R = np.empty((3, 3))
    rotation_from_quaternion(x_P[0], x_P[1], x_P[2], x_P[3], R)
    w = x_P[7:10]
    v = x_P[10:13]
    l = np.empty(n)
    nv = np.empty((n, 3))
    b = np.empty((n, 3))
    cable_geometry(m.U, m.S, m.r, m.k, x_P[4:7], R, l, nv, b)
    for a in range(6):
        F_P[a] = 0.0
    slack = 0
    for i in range(n):
        # Velocity of the platform anchor B_i = p + b_i: v + w x b_i.
        vb0 = v[0] + w[1] * b[i, 2] - w[2] * b[i, 1]
        vb1 = v[1] + w[2] * b[i, 0] - w[0] * b[i, 2]
        vb2 = v[2] + w[0] * b[i, 1] - w[1] * b[i, 0]
        l_dot = nv[i, 0] * vb0 + nv[i, 1] * vb1 + nv[i, 2] * vb2
        l0 = m.L_ref[i] - m.rho[i] * spool[i]
        l0_dot = -m.rho[i] * spool[n + i]
        stretch = l[i] - l0
        T = 0.0
        if stretch > 0.0 and l0 > 0.0:
            T = (m.EA[i] * stretch + m.damping[i] * (l_dot - l0_dot)) / l0
            if T < 0.0:
                T = 0.0
        T *= intact[i]
        if T == 0.0:
            slack += 1
        tensions[i] = T
        # The cable pulls B_i towards the frame: force -T n_i, torque b_i x (-T n_i).
        f0, f1, f2 = -T * nv[i, 0], -T * nv[i, 1], -T * nv[i, 2]
        F_P[0] += b[i, 1] * f2 - b[i, 2] * f1
        F_P[1] += b[i, 2] * f0 - b[i, 0] * f2
        F_P[2] += b[i, 0] * f1 - b[i, 1] * f0
        F_P[3] += f0
        F_P[4] += f1
        F_P[5] += f2
    return slack


@njit(**_JIT)
def cable_tensions_catenary(m, x_P, spool, intact, HV, tensions, F_P):
    """As :func:`cable_tensions` with each cable an elastic catenary (:mod:`cdpr_drake.cables.catenary`).

    Cable i pulls the platform along its end tangent with the catenary's force
    f_B plus the damper c / l0 (c_dot - l0_dot) along it (c the chord), and
    its winch with the frame-end tension T_A plus the damper: ``tensions``
    (n,) are those winch-side tensions. ``HV`` (n, 2), each catenary's (H, V),
    is the warm start in and the solution out. A cable counts as slack when it
    pulls the platform with less than its own weight w l0 (a straight one:
    when its tension is 0). Returns the number of slack cables.
    """
    n = m.U.shape[0]
    R = np.empty((3, 3))
    rotation_from_quaternion(x_P[0], x_P[1], x_P[2], x_P[3], R)
    p = x_P[4:7]
    w = x_P[7:10]
    v = x_P[10:13]
    sol = np.empty(2)
    for a in range(6):
        F_P[a] = 0.0
    slack = 0
    for i in range(n):
        b0 = R[0, 0] * m.S[i, 0] + R[0, 1] * m.S[i, 1] + R[0, 2] * m.S[i, 2]
        b1 = R[1, 0] * m.S[i, 0] + R[1, 1] * m.S[i, 1] + R[1, 2] * m.S[i, 2]
        b2 = R[2, 0] * m.S[i, 0] + R[2, 1] * m.S[i, 1] + R[2, 2] * m.S[i, 2]
        d0, d1, d2 = p[0] + b0 - m.U[i, 0], p[1] + b1 - m.U[i, 1], p[2] + b2 - m.U[i, 2]
        l0 = m.L_ref[i] - m.rho[i] * spool[i]
        if l0 <= 0.0 or intact[i] == 0.0:
            tensions[i] = 0.0
            slack += 1
            continue
        h = math.sqrt(d0 * d0 + d1 * d1)
        c = math.sqrt(h * h + d2 * d2)
        catenary_solve(h, d2, l0, m.EA[i], m.weight[i], HV[i, 0], HV[i, 1], sol)
        H, V = sol[0], sol[1]
        HV[i, 0], HV[i, 1] = H, V
        ex, ey = (d0 / h, d1 / h) if h > 0.0 else (0.0, 0.0)
        f0, f1, f2 = -H * ex, -H * ey, -V
        T_B = math.sqrt(H * H + V * V)
        T_A = math.sqrt(H * H + (V - m.weight[i] * l0) ** 2)
        vb0 = v[0] + w[1] * b2 - w[2] * b1
        vb1 = v[1] + w[2] * b0 - w[0] * b2
        vb2 = v[2] + w[0] * b1 - w[1] * b0
        c_dot = (d0 * vb0 + d1 * vb1 + d2 * vb2) / c
        damper = m.damping[i] * (c_dot + m.rho[i] * spool[n + i]) / l0
        if T_B > 0.0:
            scale = max(T_B + damper, 0.0) / T_B
            f0, f1, f2 = f0 * scale, f1 * scale, f2 * scale
            T_B *= scale
        tensions[i] = max(T_A + damper, 0.0)
        if T_B <= m.weight[i] * l0:
            slack += 1
        F_P[0] += b1 * f2 - b2 * f1
        F_P[1] += b2 * f0 - b0 * f2
        F_P[2] += b0 * f1 - b1 * f0
        F_P[3] += f0
        F_P[4] += f1
        F_P[5] += f2
    return slack


@njit(**_JIT)
def spool_acceleration(m, spool, torque, tensions, out):
    """theta_ddot (n,) of the spools under motor torques (n,) and cable tensions (n,)."""
    n = m.U.shape[0]
    for i in range(n):
        theta_dot = spool[n + i]
        friction = m.viscous[i] * theta_dot + m.coulomb[i] * math.tanh(theta_dot / m.omega_eps)
        out[i] = (torque[i] - m.rho[i] * tensions[i] - friction) / m.inertia[i]


@njit(**_JIT)
def spool_step(m, spool, torque, tensions, h, out):
    """The spool state (2n,) one step h (s) on, semi-implicit Euler: theta_dot first, then theta."""
    n = m.U.shape[0]
    acc = np.empty(n)
    spool_acceleration(m, spool, torque, tensions, acc)
    for i in range(n):
        out[n + i] = spool[n + i] + h * acc[i]
        out[i] = spool[i] + h * out[n + i]


@njit(**_JIT)
def encoder_sample(theta, offset, q, alpha, gain, old, new):
    """One encoder sample (2n,): [quantised angles (step q; 0 = exact); filtered speed].

    ``old`` is the previous sample; the speed is alpha old_speed + gain
    (theta_k - theta_(k-1)), a first-order low-pass of the count difference.
    """
    n = offset.shape[0]
    for i in range(n):
        reading = theta[i] + offset[i]
        if q > 0.0:
            reading = np.round(reading / q) * q
        new[n + i] = alpha * old[n + i] + gain * (reading - old[i])
        new[i] = reading


@njit(**_JIT)
def spool_reference(m, pose, pose_dot, f, out):
    """Desired spool state [theta; theta_dot] (2n,) for a pose (6,) moving with pose_dot (6,).

    theta = (L_ref - l0) / rho with l0 the nominal model's unstretched length
    (:func:`nominal_unstretched_length`) under the planned tensions f (n,), and
    theta_dot = -l_dot / rho (the stretch rate neglected).
    """
    n = m.U.shape[0]
    l, l_dot = np.empty(n), np.empty(n)
    ik_with_rates(m.U, m.S, m.r, m.k, pose, pose_dot, l, l_dot)
    for i in range(n):
        out[i] = (m.L_ref[i] - nominal_unstretched_length(l[i], f[i], m.EA[i])) / m.rho[i]
        out[n + i] = -l_dot[i] / m.rho[i]


@njit(**_JIT)
def spool_reference_packed(P, x, f, out):
    """:func:`spool_reference` of a packed model P (:func:`pack`) at x = [pose; pose_dot] (12,): the IK's one
    compiled call a control tick."""
    spool_reference(unpack(P, 0.0, np.ones(P.shape[0])), x[0:6], x[6:12], f, out)


@njit(**_JIT)
def spool_references(P, x, f, out):
    """:func:`spool_reference_packed` at T samples: x (T, 12), f (T, n) -> out (T, 2n)."""
    m = unpack(P, 0.0, np.ones(P.shape[0]))
    for k in range(x.shape[0]):
        spool_reference(m, x[k, 0:6], x[k, 6:12], f[k], out[k])


@njit(**_JIT)
def length_references(P, x, f, out):
    """:func:`length_reference` of a packed model at T samples: x = [l; l_dot] (T, 2n), f (T, n) -> out (T, 2n)."""
    m = unpack(P, 0.0, np.ones(P.shape[0]))
    n = P.shape[0]
    for k in range(x.shape[0]):
        length_reference(m, x[k, 0:n], x[k, n : 2 * n], f[k], out[k])


@njit(**_JIT)
def length_reference(m, l, l_dot, f, out):
    """Desired spool state (2n,) for planned cable lengths l (n,) and rates l_dot (n,), as above."""
    n = m.U.shape[0]
    for i in range(n):
        out[i] = (m.L_ref[i] - nominal_unstretched_length(l[i], f[i], m.EA[i])) / m.rho[i]
        out[n + i] = -l_dot[i] / m.rho[i]


@njit(**_JIT)
def latch_torque(command, limit, out):
    """The motor drivers' latched torque (n,): the command clipped to +-limit (N m)."""
    for i in range(command.shape[0]):
        out[i] = min(max(command[i], -limit[i]), limit[i])


def evaluate(
    m: WinchModel, x_P: np.ndarray, spool: np.ndarray, intact: np.ndarray | None = None, catenary: bool = False
) -> tuple[np.ndarray, np.ndarray, int]:
    """Tensions (n,), the platform force F_P (6,) and the slack count, at one state (cold-started
    catenaries with ``catenary``)."""
    tensions, F_P = np.empty(m.n), np.empty(6)
    args = (
        m,
        np.ascontiguousarray(x_P, dtype=float),
        np.ascontiguousarray(spool, dtype=float),
        np.ones(m.n) if intact is None else np.ascontiguousarray(intact, dtype=float),
    )
    if catenary:
        slack = cable_tensions_catenary(*args, np.full((m.n, 2), -1.0), tensions, F_P)
    else:
        slack = cable_tensions(*args, tensions, F_P)
    return tensions, F_P, slack


__all__ = [
    "COULOMB_SMOOTHING_SPEED",
    "PLATFORM_STATE_SIZE",
    "CatenaryResult",
    "elastic_catenary",
    "WinchModel",
    "cable_tensions",
    "cable_tensions_catenary",
    "encoder_sample",
    "evaluate",
    "latch_torque",
    "length_reference",
    "length_references",
    "pack",
    "PACKED_COLUMNS",
    "nominal_unstretched_length",
    "rotation_from_quaternion",
    "spool_acceleration",
    "spool_reference",
    "spool_reference_packed",
    "spool_references",
    "spool_step",
    "unpack",
    "stretched_length",
    "unstretched_length",
]
