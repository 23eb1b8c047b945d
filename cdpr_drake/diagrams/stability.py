"""Stability of the sampled cable-control loop, linearised at a static pose.

The plant (platform, spools, elastic cables) is linearised by central
differences of Drake's time derivatives in minimal coordinates
xi = [dp, dphi, theta, v, w, theta_dot] (28 for 8 cables), discretised with a
zero-order hold at the control period h, and closed with the loop as the
diagram runs it: at t_k the held torque is computed from the encoder sample of
t_(k-1) (one sample of delay) and the PID integral, then the encoders sample
and filter. The loop is stable iff the spectral radius of the closed-loop map
is below 1; the gain margin is the factor on (kp, ki, kd) that brings it to 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from cdpr_drake.cable_model import WinchModel, evaluate, spool_acceleration, unstretched_length
from cdpr_drake.diagrams.plant import add_cdpr_plant
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.robot import CableRobot
from cdpr_drake.sim_config import SimulationConfig
from cdpr_drake.statics import tension_distribution


@dataclass(frozen=True)
class LoopStability:
    """The linearised sampled loop at one pose.

    Attributes:
        spectral_radius: largest |eigenvalue| of the closed-loop map (< 1: stable).
        gain_margin: the factor on all PID gains at which the loop turns unstable.
        gain_margin_db: 20 log10(gain_margin).
        dominant_hz, dominant_damping: frequency (Hz) and damping ratio of the
            least damped closed-loop mode.
        open_loop_hz: undamped frequencies of the plant's modes (Hz), ascending.
    """

    spectral_radius: float
    gain_margin: float
    gain_margin_db: float
    dominant_hz: float
    dominant_damping: float
    open_loop_hz: np.ndarray


def _linear_plant(robot: CableRobot, pose: np.ndarray, config: SimulationConfig):
    """(A, B) of the continuous plant in xi coordinates, and n.

    The platform's accelerations are the MultibodyPlant's under the cables'
    force; the spools' follow :func:`cdpr_drake.cable_model.spool_acceleration`.
    """
    n = robot.n_cables
    L_ref = inverse_kinematics(robot, robot.home_pose)
    model = WinchModel.from_robot(robot, L_ref, ea_scale=1.0 + config.ea_error, coulomb=False)
    builder = DiagramBuilder()
    parts = add_cdpr_plant(builder, robot)
    builder.ExportInput(parts.plant.get_applied_generalized_force_input_port(), "cable_force")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant = parts.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)

    # Equilibrium: the platform at pose, the spools where the planned tensions hold it.
    f = tension_distribution(robot, pose, method="qp").tensions
    l = inverse_kinematics(robot, pose)
    theta0 = (L_ref - unstretched_length(l, f, model.EA)) / robot.spool_radius
    u0 = robot.spool_radius * f
    R0 = RotationMatrix(RollPitchYaw(pose[3:]))

    def xdot(xi: np.ndarray, u: np.ndarray) -> np.ndarray:
        dp, dphi, theta = xi[:3], xi[3:6], xi[6 : 6 + n]
        w, v, theta_dot = xi[6 + n : 9 + n], xi[9 + n : 12 + n], xi[12 + n :]
        angle = np.linalg.norm(dphi)
        R = (RotationMatrix(AngleAxis(angle, dphi / angle)) if angle > 0 else RotationMatrix()) @ R0
        plant.SetFreeBodyPose(plant_context, parts.platform, RigidTransform(R, pose[:3] + dp))
        plant.SetVelocities(plant_context, np.r_[w, v])
        spool = np.r_[theta, theta_dot]
        tensions, force, _ = evaluate(model, plant.GetPositionsAndVelocities(plant_context), spool)
        diagram.get_input_port(0).FixValue(context, force)
        vdot = diagram.EvalTimeDerivatives(context).CopyToVector()[plant.num_positions() :]
        theta_ddot = np.empty(n)
        spool_acceleration(model, spool, u, tensions, theta_ddot)
        return np.r_[v, w, theta_dot, vdot, theta_ddot]  # d/dt of [dp, dphi, theta] and of [w, v, theta_dot]

    m = 12 + 2 * n
    xi0 = np.zeros(m)
    xi0[6 : 6 + n] = theta0
    A = np.empty((m, m))
    B = np.empty((m, n))
    for j in range(m):
        e = np.zeros(m)
        e[j] = 1e-7
        A[:, j] = (xdot(xi0 + e, u0) - xdot(xi0 - e, u0)) / 2e-7
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1e-6
        B[:, j] = (xdot(xi0, u0 + e) - xdot(xi0, u0 - e)) / 2e-6
    return A, B, n


def _closed_loop(Ad, Bd, n, config: SimulationConfig, gain: float) -> np.ndarray:
    """The closed-loop map on [x; theta_m; omega_f; z]."""
    m = Ad.shape[0]
    h = config.control_period
    alpha = np.exp(-2 * np.pi * config.velocity_filter_hz * h)
    g = (1 - alpha) / h
    C = np.zeros((n, m))
    C[:, 6 : 6 + n] = np.eye(n)
    kp, ki, kd = gain * config.kp, gain * config.ki, gain * config.kd
    I = np.eye(n)
    # u_k = -kp theta_m - kd omega_f + ki z ; x+ = Ad x + Bd u_k
    # theta_m+ = C x ; omega_f+ = alpha omega_f + g (C x - theta_m) ; z+ = z - h C x
    size = m + 3 * n
    M = np.zeros((size, size))
    sx, sm, sw, sz = slice(0, m), slice(m, m + n), slice(m + n, m + 2 * n), slice(m + 2 * n, size)
    M[sx, sx] = Ad
    M[sx, sm] = -kp * Bd
    M[sx, sw] = -kd * Bd
    M[sx, sz] = ki * Bd
    M[sm, sx] = C
    M[sw, sx] = g * C
    M[sw, sm] = -g * I
    M[sw, sw] = alpha * I
    M[sz, sx] = -h * C
    M[sz, sz] = I
    return M


def loop_stability(
    robot: CableRobot, config: SimulationConfig | None = None, pose: np.ndarray | None = None
) -> LoopStability:
    """Linear stability of the sampled spool-angle PID loop at ``pose`` (default: home)."""
    config = config or SimulationConfig()
    pose = robot.home_pose if pose is None else np.asarray(pose, float)
    A, B, n = _linear_plant(robot, pose, config)
    m = A.shape[0]
    h = config.control_period
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((n, m + n))]]) * h)
    Ad, Bd = E[:m, :m], E[:m, m:]

    def radius(gain: float) -> tuple[float, np.ndarray]:
        eig = np.linalg.eigvals(_closed_loop(Ad, Bd, n, config, gain))
        return float(np.max(np.abs(eig))), eig

    rho, eig = radius(1.0)
    lo, hi = (1.0, 1.0)
    if rho < 1:
        hi = 2.0
        while radius(hi)[0] < 1 and hi < 1e4:
            lo, hi = hi, hi * 2
        for _ in range(40):
            mid = np.sqrt(lo * hi)
            lo, hi = (mid, hi) if radius(mid)[0] < 1 else (lo, mid)
        margin = lo
    else:
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if radius(mid)[0] < 1 else (lo, mid)
        margin = lo
    k = int(np.argmax(np.abs(eig)))
    s = np.log(eig[k] + 0j) / h
    omega = abs(s)
    wn = np.sort(np.abs(np.linalg.eigvals(A)))
    return LoopStability(
        rho,
        float(margin),
        float(20 * np.log10(max(margin, 1e-300))),
        float(omega / (2 * np.pi)),
        float(-s.real / omega) if omega > 0 else 1.0,
        np.unique(np.round(wn / (2 * np.pi), 1)),
    )
