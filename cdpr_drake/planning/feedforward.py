"""The planned tensions and winch torques along a trajectory (the controller's feed-forward).

For each sample of the plan: the tension distribution (minimum-norm QP) that
balances gravity and the inertial wrench of the planned motion, and the spool
torque that produces it, tau = rho f + J_r theta_ddot + b theta_dot with
theta = (L_ref - l0) / rho, so theta_dot = -l_dot / rho. Where no feasible
tensions exist (an inconsistent cable-space plan, say) the improved closed
form is clipped to the limits. Computed once, offline, so the control loop
only reads a trajectory.

With the catenary nominal model (``nominal="catenary"``) the tensions are
planned on the cables' end tangents (:func:`cdpr_drake.cables.sag.sag_tension_distribution`),
the torque pulls the winch-end tension, and ``length_correction`` is the
sag-aware unstretched length minus the straight nominal one
(:func:`cdpr_drake.cables.winch_law.nominal_unstretched_length`), which the IK adds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.cables.sag import sag_columns_at, sag_tension_distribution
from cdpr_drake.cables.winch_law import (
    COULOMB_SMOOTHING_SPEED,
    WinchModel,
    length_references,
    nominal_unstretched_length,
    pack,
    spool_references,
)
from cdpr_drake.kinematics.loop_closure import home_lengths, structure_matrix
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.checks import sample_motion
from cdpr_drake.statics.payload import PayloadSchedule, motion_wrench
from cdpr_drake.statics.tensions import gravity_wrench, min_norm_tensions_for, tension_distribution


@dataclass(frozen=True)
class FeedforwardPlan:
    """Planned tensions (n rows, N; at the platform ends) and spool torques (n rows, N m) as trajectories;
    with the catenary nominal model, the sag's length correction (n rows, m), else None."""

    tensions: PiecewisePolynomial
    torques: PiecewisePolynomial
    feasible_fraction: float
    length_correction: PiecewisePolynomial | None = None


MARGIN_BISECTIONS = 8
"""Where the full tension margin is infeasible, the largest feasible one is found to margin / 2^8."""


def _straight_tensions(robot, poses, wrench, lo, hi):
    """Minimum-norm tensions on the chords within per-sample limits lo, hi (N, n): (f, f_winch, l0, ok)."""
    f, ok = min_norm_tensions_for(structure_matrix(robot, poses), wrench, lo, hi)
    return f, f, np.zeros_like(f), ok


def _sag_tensions(robot, poses, wrench, lo, hi):
    """The same on the catenaries' end tangents, with the winch-end tensions and the unstretched lengths."""
    sag = sag_tension_distribution(robot, poses, wrench, f_min=lo, f_max=hi)
    return sag.tensions, sag.tensions_A, sag.unstretched_lengths, sag.feasible


def _with_margin(robot, poses, wrench, margin, solve):
    """Tensions within [f_min + m_k, f_max - m_k] with, at each sample k, m_k the full ``margin`` where that
    is feasible and else the largest feasible one (bisection), so that the planned tensions stay continuous
    where the margin runs out (a hard switch to [f_min, f_max] steps them by the margin in one sample)."""
    N = poses.shape[0]

    def limits(m):
        m = np.asarray(m, float).reshape(-1, 1)
        return robot.f_min + m, np.maximum(robot.f_max - m, robot.f_min + m)

    f, winch, l0, ok = (np.array(a, copy=True) for a in solve(robot, poses, wrench, *limits(np.full(N, margin))))
    if margin > 0 and not ok.all():
        bad = np.flatnonzero(~ok)
        g, gw, gl, gok = solve(robot, poses[bad], wrench[bad], *limits(np.zeros(bad.size)))
        f[bad], winch[bad], l0[bad], ok[bad] = g, gw, gl, gok
        bad = bad[gok]
        lo_m, hi_m = np.zeros(bad.size), np.full(bad.size, float(margin))
        for _ in range(MARGIN_BISECTIONS):
            mid = (lo_m + hi_m) / 2
            g, gw, gl, gok = solve(robot, poses[bad], wrench[bad], *limits(mid))
            keep = bad[gok]
            f[keep], winch[keep], l0[keep] = g[gok], gw[gok], gl[gok]
            lo_m, hi_m = np.where(gok, mid, lo_m), np.where(gok, hi_m, mid)
    return f, winch, l0, ok


def static_tensions(robot: CableRobot, poses: np.ndarray, tension_margin: float = 0.0) -> np.ndarray:
    """(N, n) the tensions the feed-forward plans for the platform at rest at ``poses`` (N, 6), N (straight
    cables; the margin as in :func:`plan_feedforward`)."""
    poses = np.atleast_2d(np.asarray(poses, float))
    wrench = gravity_wrench(robot, poses)
    f, _, _, ok = _with_margin(robot, poses, wrench, tension_margin, _straight_tensions)
    if not ok.all():
        f[~ok] = tension_distribution(robot, poses[~ok], wrench[~ok], method="qp", compute_violation=False).tensions
    return f


def plan_feedforward(
    robot: CableRobot,
    traj: PiecewisePolynomial,
    space: str | None = None,
    rate_hz: float = 200.0,
    enabled: bool = True,
    payload_mass: float | PayloadSchedule = 0.0,
    tension_margin: float = 0.0,
    nominal: str = "straight",
    coulomb: bool = True,
) -> FeedforwardPlan:
    """The feed-forward of ``traj`` (with a fixed payload or a schedule); zeros when ``enabled`` is False.

    Tensions are planned within [f_min + tension_margin, f_max - tension_margin] (N)
    where that is feasible, and with the largest feasible margin where it is not. ``nominal``: "straight" or
    "catenary" (see the module docstring). ``coulomb``: the torques include the spools' Coulomb
    friction at the planned speeds (when the plant has it: :attr:`SimulationConfig.coulomb_friction`).
    """
    t, poses, twists, acc, lengths, rates, accel, _ = sample_motion(robot, traj, space, rate_hz)
    n = robot.n_cables
    if not enabled:
        zero = PiecewisePolynomial.ZeroOrderHold([t[0], t[-1]], np.zeros((n, 2)))
        return FeedforwardPlan(zero, zero, 1.0)
    wrench = motion_wrench(robot, t, poses, twists, acc, payload_mass)
    solve = _sag_tensions if nominal == "catenary" else _straight_tensions
    f, winch_side, l0, feasible = _with_margin(robot, poses, wrench, tension_margin, solve)
    bad = ~feasible
    if bad.any():
        fallback = tension_distribution(
            robot, poses[bad], wrench[bad], method="improved_closed_form", compute_violation=False
        )
        f[bad] = np.clip(fallback.tensions, robot.f_min, robot.f_max)
        if nominal == "catenary":  # the sag of the clipped tensions: the correction stays continuous
            cols = sag_columns_at(robot, poses[bad], f[bad])
            winch_side[bad], l0[bad] = cols.tensions_A, cols.unstretched_lengths
        else:
            winch_side[bad] = f[bad]
    correction = None
    if nominal == "catenary":
        correction = l0 - nominal_unstretched_length(lengths, f, robot.cable_EA)
    rho = robot.spool_radius
    theta_dot, theta_ddot = -rates / rho, -accel / rho
    friction = robot.spool_viscous_friction * theta_dot
    if coulomb:
        friction = friction + robot.spool_coulomb_friction * np.tanh(theta_dot / COULOMB_SMOOTHING_SPEED)
    torques = rho * winch_side + robot.rotor_inertia * theta_ddot + friction
    return FeedforwardPlan(
        PiecewisePolynomial.FirstOrderHold(t, f.T),
        PiecewisePolynomial.FirstOrderHold(t, torques.T),
        float(np.mean(feasible)),
        None if correction is None else PiecewisePolynomial.FirstOrderHold(t, correction.T),
    )


def sampled_spool_reference(
    robot: CableRobot,
    trajectory: PiecewisePolynomial,
    space: str,
    feedforward: FeedforwardPlan,
    period: float,
    t_end: float | None = None,
) -> PiecewisePolynomial:
    """The desired spool state [theta; theta_dot] (2n rows; rad, rad/s) of a plan, sampled once at every
    control tick k ``period`` from 0 to ``t_end`` (default: the plan's and the feed-forward's end) and held
    linearly between ticks.

    At each tick it is what the IK LeafSystem (:class:`cdpr_drake.systems.InverseKinematicsSystem`, or
    :class:`~cdpr_drake.systems.CableSpaceReference` in cable space) computes there: the same kernel on the
    same samples of the plan, its planned tensions and its sag correction; after the end it holds the last
    value, as the plan does. A Drake ``TrajectorySource`` of it replaces the IK in the loop (the settings'
    ``ik: precomputed``), so that no Python runs for the reference during the run.
    """
    ends = [trajectory.end_time(), feedforward.tensions.end_time()]
    if feedforward.length_correction is not None:
        ends.append(feedforward.length_correction.end_time())
    t_last = max(ends) if t_end is None else float(t_end)
    ticks = np.arange(int(np.ceil(t_last / period - 1e-9)) + 2) * period
    values = np.c_[trajectory.vector_values(ticks).T, trajectory.MakeDerivative(1).vector_values(ticks).T]
    f = np.ascontiguousarray(feedforward.tensions.vector_values(ticks).T)
    nominal = WinchModel.from_robot(robot, home_lengths(robot), coulomb=False)
    out = np.empty((ticks.size, 2 * robot.n_cables))
    kernel = spool_references if space == "task" else length_references
    kernel(pack(nominal), np.ascontiguousarray(values), f, out)
    if feedforward.length_correction is not None:
        n = robot.n_cables
        out[:, :n] -= feedforward.length_correction.vector_values(ticks).T / robot.spool_radius
    return PiecewisePolynomial.FirstOrderHold(ticks, out.T)
