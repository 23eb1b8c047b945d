"""Elastic, unilateral cables between winch spools and the platform (no Diagram here).

Cable i is a spring-damper that can only pull:

    T_i = max(0, EA_i / l0_i (l_i - l0_i) + c_i / l0_i (l_dot_i - l0_dot_i)),

with l_i the geometric length (frame to platform, from the platform pose by
the kinematics), l0_i = L_ref_i - rho_i theta_i the unstretched length paid
out by spool i (theta_i > 0 reels cable in), EA the axial stiffness and c the
damping per unit length (N s). The damper acts on the stretch rate, so a cable
moving with its spool adds no force; a slack cable (l_i <= l0_i) gives exactly 0.

State layout (Drake's, for a plant whose first body is the free platform and
whose next n joints are the spools): q = [q_WP (w, x, y, z); p_WPo; theta],
v = [w_WP; v_WPo; theta_dot], all in W. Generalized forces: [tau_Po_W; f_Po_W;
spool torques], with the spool torque -rho_i T_i (the cable pulls it out) less
a smoothed Coulomb friction -tau_c tanh(theta_dot / omega_eps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from cdpr_drake._kernels import cable_geometry
from cdpr_drake.robot import CableRobot

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@dataclass(frozen=True)
class CableParameters:
    """Everything the cable-force kernel needs, as contiguous float arrays (n,)."""

    U: np.ndarray
    S: np.ndarray
    radii: np.ndarray
    axes: np.ndarray
    L_ref: np.ndarray  # unstretched length at theta = 0 (m)
    rho: np.ndarray  # spool radius (m)
    EA: np.ndarray  # axial stiffness (N)
    damping: np.ndarray  # c l0 (N s)
    coulomb: np.ndarray  # spool Coulomb friction (N m)
    omega_eps: float  # smoothing speed of the Coulomb friction (rad/s)
    intact: np.ndarray  # 1.0 for a working cable, 0.0 for a broken one

    @staticmethod
    def from_robot(
        robot: CableRobot, L_ref: np.ndarray, ea_scale: float = 1.0, coulomb: bool = True, omega_eps: float = 0.05
    ) -> CableParameters:
        """Parameters of ``robot`` (optionally with its EA scaled, as the 'real' plant)."""

        def c(a):
            return np.ascontiguousarray(a, dtype=float)

        n = robot.n_cables
        return CableParameters(
            c(robot.frame_anchors),
            c(robot.platform_anchors),
            c(robot.pulley_radii),
            c(robot.pulley_axes),
            c(L_ref),
            c(robot.spool_radius),
            c(robot.cable_EA * ea_scale),
            c(robot.cable_damping),
            c(robot.spool_coulomb_friction if coulomb else np.zeros(n)),
            float(omega_eps),
            np.ones(n),
        )


@njit(**_JIT)
def _quat_to_R(qw, qx, qy, qz, R):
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
def cable_forces(x, U, S, radii, axes, L_ref, rho, EA, damping, coulomb, omega_eps, intact, tensions, gen):
    """Tensions (n,) and generalized forces gen (6 + n,) from the plant state x = [q; v].

    Returns the number of slack cables.
    """
    n = U.shape[0]
    nq = 7 + n
    R = np.empty((3, 3))
    _quat_to_R(x[0], x[1], x[2], x[3], R)
    p = x[4:7]
    w = x[nq : nq + 3]
    v = x[nq + 3 : nq + 6]
    l = np.empty(n)
    nv = np.empty((n, 3))
    b = np.empty((n, 3))
    cable_geometry(U, S, radii, axes, p, R, l, nv, b)
    for a in range(6):
        gen[a] = 0.0
    slack = 0
    for i in range(n):
        # Velocity of the platform anchor B_i = p + b_i: v + w x b_i.
        vb0 = v[0] + w[1] * b[i, 2] - w[2] * b[i, 1]
        vb1 = v[1] + w[2] * b[i, 0] - w[0] * b[i, 2]
        vb2 = v[2] + w[0] * b[i, 1] - w[1] * b[i, 0]
        l_dot = nv[i, 0] * vb0 + nv[i, 1] * vb1 + nv[i, 2] * vb2
        theta = x[7 + i]
        theta_dot = x[nq + 6 + i]
        l0 = L_ref[i] - rho[i] * theta
        l0_dot = -rho[i] * theta_dot
        stretch = l[i] - l0
        T = 0.0
        if stretch > 0.0 and l0 > 0.0:
            T = (EA[i] * stretch + damping[i] * (l_dot - l0_dot)) / l0
            if T < 0.0:
                T = 0.0
        T *= intact[i]
        if T == 0.0:
            slack += 1
        tensions[i] = T
        # The cable pulls B_i towards the frame: force -T n_i, torque b_i x (-T n_i).
        f0, f1, f2 = -T * nv[i, 0], -T * nv[i, 1], -T * nv[i, 2]
        gen[0] += b[i, 1] * f2 - b[i, 2] * f1
        gen[1] += b[i, 2] * f0 - b[i, 0] * f2
        gen[2] += b[i, 0] * f1 - b[i, 1] * f0
        gen[3] += f0
        gen[4] += f1
        gen[5] += f2
        gen[6 + i] = -rho[i] * T - coulomb[i] * math.tanh(theta_dot / omega_eps)
    return slack


def evaluate(params: CableParameters, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Tensions (n,), generalized forces (6 + n,) and the slack count at plant state x."""
    n = params.U.shape[0]
    tensions = np.empty(n)
    gen = np.empty(6 + n)
    slack = cable_forces(
        np.ascontiguousarray(x, dtype=float),
        params.U,
        params.S,
        params.radii,
        params.axes,
        params.L_ref,
        params.rho,
        params.EA,
        params.damping,
        params.coulomb,
        params.omega_eps,
        params.intact,
        tensions,
        gen,
    )
    return tensions, gen, slack
