"""The planned tensions and winch torques along a trajectory (the controller's feed-forward).

For each sample of the plan: the tension distribution (minimum-norm QP) that
balances gravity and the inertial wrench of the planned motion, and the spool
torque that produces it, tau = rho f + J_r theta_ddot + b theta_dot with
theta = (L_ref - l0) / rho, so theta_dot = -l_dot / rho. Where no feasible
tensions exist (an inconsistent cable-space plan, say) the improved closed
form is clipped to the limits. Computed once, offline, so the control loop
only reads a trajectory.

With the catenary nominal model (``nominal="catenary"``) the tensions are
planned on the cables' end tangents (:func:`cdpr_drake.sag.sag_tension_distribution`),
the torque pulls the winch-end tension, and ``length_correction`` is the
sag-aware unstretched length minus the straight nominal one
(:func:`cdpr_drake.cable_model.nominal_unstretched_length`), which the IK adds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.cable_model import nominal_unstretched_length
from cdpr_drake.payload import PayloadSchedule, motion_wrench
from cdpr_drake.robot import CableRobot
from cdpr_drake.sag import sag_tension_distribution
from cdpr_drake.statics import tension_distribution
from cdpr_drake.trajectory_check import sample_motion


@dataclass(frozen=True)
class FeedforwardPlan:
    """Planned tensions (n rows, N; at the platform ends) and spool torques (n rows, N m) as trajectories;
    with the catenary nominal model, the sag's length correction (n rows, m), else None."""

    tensions: PiecewisePolynomial
    torques: PiecewisePolynomial
    feasible_fraction: float
    length_correction: PiecewisePolynomial | None = None


def plan_feedforward(
    robot: CableRobot,
    traj: PiecewisePolynomial,
    space: str | None = None,
    rate_hz: float = 200.0,
    enabled: bool = True,
    payload_mass: float | PayloadSchedule = 0.0,
    tension_margin: float = 0.0,
    nominal: str = "straight",
) -> FeedforwardPlan:
    """The feed-forward of ``traj`` (with a fixed payload or a schedule); zeros when ``enabled`` is False.

    Tensions are planned within [f_min + tension_margin, f_max - tension_margin] (N)
    where that is feasible, within [f_min, f_max] where it is not. ``nominal``: "straight" or
    "catenary" (see the module docstring).
    """
    t, poses, twists, acc, lengths, rates, accel, _ = sample_motion(robot, traj, space, rate_hz)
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
    feasible = qp.feasible
    winch_side, correction = f, None
    if nominal == "catenary":
        inner_limits = dict(
            f_min=robot.f_min + tension_margin,
            f_max=np.maximum(robot.f_max - tension_margin, robot.f_min + tension_margin),
        )
        sag = sag_tension_distribution(robot, poses, wrench, **inner_limits)
        if tension_margin > 0 and not sag.feasible.all():
            wide = sag_tension_distribution(robot, poses[~sag.feasible], wrench[~sag.feasible])
            for name in ("tensions", "tensions_A", "unstretched_lengths"):
                getattr(sag, name)[~sag.feasible] = getattr(wide, name)
            sag.feasible[~sag.feasible] = wide.feasible
        ok = sag.feasible & np.isfinite(sag.tensions).all(axis=1)
        f = np.where(ok[:, None], sag.tensions, f)
        winch_side = np.where(ok[:, None], sag.tensions_A, f)
        straight_l0 = nominal_unstretched_length(lengths, f, robot.cable_EA)
        correction = np.where(ok[:, None], sag.unstretched_lengths - straight_l0, 0.0)
        feasible = ok
    rho = robot.spool_radius
    theta_dot, theta_ddot = -rates / rho, -accel / rho
    torques = rho * winch_side + robot.rotor_inertia * theta_ddot + robot.spool_viscous_friction * theta_dot
    return FeedforwardPlan(
        PiecewisePolynomial.FirstOrderHold(t, f.T),
        PiecewisePolynomial.FirstOrderHold(t, torques.T),
        float(np.mean(feasible)),
        None if correction is None else PiecewisePolynomial.FirstOrderHold(t, correction.T),
    )
