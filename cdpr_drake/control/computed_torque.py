"""Task-space computed-torque control of a cable robot (after CASPR's ComputedTorqueController), no Diagram here.

At each control step, from the encoders' spool angles and speeds and the plan:

    e_x = J^+ (-rho (theta_m - theta_d)),  e_v = J^+ (-rho (omega_m - theta_dot_d))   (pose and twist error)
    da  = -(Kp e_x + Kd e_v + Ki int e_x)                                             (acceleration to add)
    f   = clip(f_ff + A^+ M da, f_min, f_max)                                         (tensions)
    tau = tau_ff + rho (f - f_ff) + k_s (theta_d - theta_m) + d_s (theta_dot_d - omega_m)

J (n, 6) is the velocity Jacobian at the planned pose, A = -J^T the structure
matrix, M the platform's mass matrix about Po (so the task gains are
accelerations per metre and radian, the same for every robot: Kp = (2 zeta + 1) w^2,
Kd = (2 zeta + 1) w, Ki = w^3, the poles of (s^2 + 2 zeta w s + w^2)(s + w)),
f_ff and tau_ff the feed-forward's tensions and torques (gravity, the plan's
inertia, friction), theta_d the stretch-compensated spool reference. The last
two terms are an inner cable-space PD (k_s, d_s per cable: the designed PID's
proportional and derivative gains, :func:`cdpr_drake.control.design.design_pid`):
with torque-controlled spools alone the platform is held by commanded forces
only, and a robot whose cables pull against each other in a direction they
barely see (negative geometric stiffness) drifts away faster than a task-space
loop through one sample of delay can catch; the inner loop keeps the cables'
own stiffness, and the task-space loop adds the platform's inertia and the
pose integral. The pose error comes from the lengths by the Jacobian, to first
order; J's pseudo-inverses are damped least squares with lambda = ``regularization``
times J's largest singular value, chosen with the frequency (:data:`REGULARIZATIONS`):
a direction the cables barely see (the straight seed's yaw) gets bounded gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdpr_drake.control.design import (
    OTHER_DAMPING,
    PLATFORM_DAMPING,
    LoopGains,
    discretize,
    linear_plants,
    loop_metrics,
    platform_mass_matrix,
    rpy_matrix,
)
from cdpr_drake.kinematics.loop_closure import jacobian
from cdpr_drake.model.robot import CableRobot

REGULARIZATIONS = (0.005, 0.02, 0.08, 0.3)
"""The damped-least-squares factors :func:`natural_frequency` tries, smallest (stiffest in weak directions) first."""


@dataclass(frozen=True)
class TaskGains:
    """The task-space gains kp, kd, ki (1/s^2, 1/s, 1/s^3) and the inner cable-space PD's k_s (n,) (N m/rad)
    and d_s (n,) (N m s/rad)."""

    kp: float
    kd: float
    ki: float
    inner_kp: np.ndarray
    inner_kd: np.ndarray
    regularization: float = REGULARIZATIONS[0]

    @staticmethod
    def from_frequency(omega: float, damping: float, inner_kp, inner_kd, regularization: float) -> TaskGains:
        """The gains of natural frequency ``omega`` (rad/s) and damping ratio ``damping``."""
        z = float(damping)
        kp, kd = np.asarray(inner_kp, float), np.asarray(inner_kd, float)
        return TaskGains((2 * z + 1) * omega**2, (2 * z + 1) * omega, omega**3, kp, kd, float(regularization))

    @staticmethod
    def from_config(config) -> TaskGains:
        """The gains of a resolved config: ct_frequency_hz, ct_damping, ct_regularization, and kp, kd as the
        inner PD."""
        omega = 2 * math.pi * float(config.computed_torque.frequency_hz)
        return TaskGains.from_frequency(
            omega, config.computed_torque.damping, config.pid.kp, config.pid.kd, config.computed_torque.regularization
        )


def error_map(
    robot: CableRobot,
    pose: np.ndarray,
    regularization: float = REGULARIZATIONS[0],
    payload_mass: float = 0.0,
    scale: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(P, G) at ``pose``: the pose error is P (theta_m - theta_d) (P = -J^+ rho, (6, n)), and the
    torque for an acceleration a is G a with G = rho (A^+) M (n, 6).

    J^+ = (J^T J + lambda^2 I)^-1 J^T, damped least squares with lambda = ``regularization`` times J's
    largest singular value (its square ``scale``, computed here when not given).
    """
    J = jacobian(robot, pose)
    rho = robot.spool_radius
    JtJ = J.T @ J
    if scale is None:
        scale = float(np.linalg.eigvalsh(JtJ)[-1])
    J_pinv = np.linalg.solve(JtJ + (regularization**2 * scale) * np.eye(6), J.T)  # (6, n)
    M = platform_mass_matrix(robot, rpy_matrix(np.asarray(pose, float)[3:]), payload_mass)
    return -J_pinv * rho[None, :], -rho[:, None] * (J_pinv.T @ M)  # A^+ = -(J^T)^+ = -(J^+)^T


def computed_torque_gains(robot: CableRobot, pose: np.ndarray, gains: TaskGains) -> LoopGains:
    """The controller linearised at ``pose``: u = -Kp theta_m - Kd omega_m + Ki z with (n, n) matrices."""
    P, G = error_map(robot, pose, gains.regularization)
    K = G @ P  # u = G da, da = -(kp e_x + kd e_v + ki int e_x), e_x = P theta_m
    return LoopGains(K * gains.kp + np.diag(gains.inner_kp), K * gains.ki, K * gains.kd + np.diag(gains.inner_kd))


def natural_frequency(
    robot: CableRobot, config, poses: np.ndarray, inner_kp, inner_kd, tensions=None
) -> tuple[float, float]:
    """(omega, regularization): the largest task-space natural frequency (rad/s) whose loop keeps its
    margin at every pose, and the damped-least-squares factor it needs.

    A search down from a twentieth of the control rate to 0.05 Hz, each
    frequency with the factors of :data:`REGULARIZATIONS` in turn, with the
    inner PD ``inner_kp``, ``inner_kd`` (n,): the first pair whose sampled
    loop stays stable with every gain doubled and meets the damping targets at
    every pose (each target lowered, as in
    :func:`cdpr_drake.control.design.design_pid`, to half the best any pair
    reaches where none reaches it); else the pair with the smallest spectral
    radius at the first pose.
    """
    poses = np.atleast_2d(np.asarray(poses, float))
    plants = linear_plants(robot, poses, 1.0 + config.plant.ea_error, tensions)
    systems = [discretize(p, config.time_step, config.control_period) for p in plants]
    omegas = [float(w) for w in np.geomspace(0.1 * math.pi / config.control_period, 2 * math.pi * 0.05, 24)]
    candidates = [(w, lam) for w in omegas for lam in REGULARIZATIONS]

    def worst(omega: float, lam: float, k: slice) -> float:
        gains = TaskGains.from_frequency(omega, config.computed_torque.damping, inner_kp, inner_kd, lam)
        out = float("inf")
        for plant, system, pose in zip(plants[k], systems[k], poses[k], strict=True):
            margin_ok, d_p, d_o = loop_metrics(plant, system, computed_torque_gains(robot, pose, gains), config)
            out = min(out, min(d_p / PLATFORM_DAMPING, d_o / OTHER_DAMPING) if margin_ok else -1.0)
        return out

    first = [worst(w, lam, slice(0, 1)) for w, lam in candidates]
    target = min(1.0, 0.5 * max(first))
    for (w, lam), score in zip(candidates, first, strict=True):
        if score >= target and score > 0 and worst(w, lam, slice(1, None)) >= target:
            return w, lam
    return candidates[int(np.argmax(first))]


__all__ = [
    "REGULARIZATIONS",
    "TaskGains",
    "computed_torque_gains",
    "error_map",
    "natural_frequency",
]
