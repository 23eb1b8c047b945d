"""The planned tensions and winch torques along a trajectory (the controller's feed-forward).

For each sample of the plan: the tension distribution (minimum-norm QP) that
balances gravity and the inertial wrench of the planned motion, and the spool
torque that produces it, tau = rho f + J_r theta_ddot + b theta_dot with
theta = (L_ref - l0) / rho, so theta_dot = -l_dot / rho. Where no feasible
tensions exist (an inconsistent cable-space plan, say) the improved closed
form is clipped to the limits. Computed once, offline, so the control loop
only reads a trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.payload import PayloadSchedule, motion_wrench
from cdpr_drake.robot import CableRobot
from cdpr_drake.statics import tension_distribution
from cdpr_drake.trajectory_check import sample_motion


@dataclass(frozen=True)
class FeedforwardPlan:
    """Planned tensions (n rows, N) and spool torques (n rows, N m) as trajectories."""

    tensions: PiecewisePolynomial
    torques: PiecewisePolynomial
    feasible_fraction: float


def plan_feedforward(
    robot: CableRobot,
    traj: PiecewisePolynomial,
    space: str | None = None,
    rate_hz: float = 200.0,
    enabled: bool = True,
    payload_mass: float | PayloadSchedule = 0.0,
    tension_margin: float = 0.0,
) -> FeedforwardPlan:
    """The feed-forward of ``traj`` (with a fixed payload or a schedule); zeros when ``enabled`` is False.

    Tensions are planned within [f_min + tension_margin, f_max - tension_margin] (N)
    where that is feasible, within [f_min, f_max] where it is not.
    """
    t, poses, twists, acc, _, rates, accel, _ = sample_motion(robot, traj, space, rate_hz)
    n = robot.n_cables
    if not enabled:
        zero = PiecewisePolynomial.ZeroOrderHold([t[0], t[-1]], np.zeros((n, 2)))
        return FeedforwardPlan(zero, zero, 1.0)
    wrench = motion_wrench(robot, t, poses, twists, acc, payload_mass)
    qp = tension_distribution(robot, poses, wrench, method="qp", compute_violation=False)
    if tension_margin > 0:
        inner = tension_distribution(
            robot,
            poses,
            wrench,
            method="qp",
            f_min=robot.f_min + tension_margin,
            f_max=np.maximum(robot.f_max - tension_margin, robot.f_min + tension_margin),
            compute_violation=False,
        )
        qp.tensions[inner.feasible] = inner.tensions[inner.feasible]
    f = qp.tensions.copy()
    bad = ~qp.feasible
    if bad.any():
        fallback = tension_distribution(
            robot, poses[bad], wrench[bad], method="improved_closed_form", compute_violation=False
        )
        f[bad] = np.clip(fallback.tensions, robot.f_min, robot.f_max)
    rho = robot.spool_radius
    theta_dot, theta_ddot = -rates / rho, -accel / rho
    torques = rho * f + robot.rotor_inertia * theta_ddot + robot.spool_viscous_friction * theta_dot
    return FeedforwardPlan(
        PiecewisePolynomial.FirstOrderHold(t, f.T),
        PiecewisePolynomial.FirstOrderHold(t, torques.T),
        float(np.mean(qp.feasible)),
    )
