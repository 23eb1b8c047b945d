"""Fault injection, detection and the supervisor that stops the robot.

| system        | role                                                                  |
|---------------|-----------------------------------------------------------------------|
| FaultyWinches | the real winches' torque limits, lowered from a fault's time on        |
| FaultMonitor  | detects faults from commanded torque, feed-forward and encoder reads   |
| Supervisor    | passes the plan through; on the first detection holds, or lowers the  |
|               | platform when the remaining cables cannot hold it                     |
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake.faults import KINDS, FaultSchedule
from cdpr_drake.robot import CableRobot

# Detection rules' thresholds (per cable), documented in docs/reliability.md.
BREAK_FRACTION = 0.6  # tension correction below -0.6 f_planned (and -1 N) ...
BREAK_SAMPLES = 10  # ... for 10 control samples: the cable no longer carries its tension
SLIP_RAD = 0.04  # an encoder step this far from the planned motion in one sample (26 counts, 0.4 mm)
SATURATION_RAD = 0.05  # spool angle error (0.5 mm of cable), or a correction above +f_planned (and 2 N), ...
SATURATION_SAMPLES = 20  # ... for 20 samples: the winch cannot follow
NOISE_RAD = 2e-3  # RMS jitter of the reading about the planned motion ...
NOISE_SAMPLES = 30  # ... for 30 samples
CORRECTION_TAU = 0.02  # s, filter on the tension correction
JITTER_TAU = 0.05  # s, filter on the jitter variance


class FaultyWinches(LeafSystem):
    """Clips the commanded spool torques (n) to each winch's limit, which a fault lowers from its time on."""

    def __init__(self, robot: CableRobot, faults: FaultSchedule) -> None:
        super().__init__()
        n = robot.n_cables
        self._limit = robot.torque_max.copy()
        self._times = faults.times("winch_saturation", n)
        self._reduced = faults.values("winch_saturation", n, np.inf)
        self._in = self.DeclareVectorInputPort("commanded_torque", n)
        self.DeclareVectorOutputPort("torque", n, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        limit = np.where(context.get_time() >= self._times, np.minimum(self._limit, self._reduced), self._limit)
        output.SetFromVector(np.clip(self._in.Eval(context), -limit, limit))


class FaultMonitor(LeafSystem):
    """Detects the four fault kinds per cable, sampled every ``period``.

    Rules, with e_i = (tau_i - tau_ff_i) / rho_i the tension correction the
    controller applies (low-pass filtered) and d_i the encoder step minus the
    planned step theta_dot_d h:
      * cable_break: e_i < -max(0.6 f_ff_i, 1 N) for 10 samples (the spool no
        longer has to pull: the cable lost its tension);
      * encoder_slip: |d_i| > 0.04 rad in one sample (the smallest slip it sees: 0.4 mm of cable);
      * winch_saturation: |theta_d_i - theta_m_i| > 0.05 rad, or e_i > max(f_ff_i, 2 N)
        (the controller asks twice the planned tension), for 20 samples;
      * encoder_noise: RMS of d_i (slips excluded) > 2 mrad for 30 samples.

    Isolation: a slipped encoder makes the controller hold its spool at a wrong
    angle, which slackens or overloads cables and shakes the others for as long
    as the reading stays wrong; those alarms are the slip's consequences, not
    faults. So once an encoder_slip is detected the other rules are silenced on
    every cable for the rest of the run (until the encoder is homed again, which
    this model does not do; the supervisor has stopped the robot by then). A
    second, independent fault after a slip therefore goes unreported.

    Input ports: torque (n), feedforward_torque (n), feedforward_tensions (n),
    measured_spool_state (2n), desired_spool_state (2n).
    Output ports: any_fault (1); detection_times (4n), time of the first detection
    per kind (rows in :data:`cdpr_drake.faults.KINDS` order) and cable, inf if none.
    """

    def __init__(self, robot: CableRobot, period: float) -> None:
        super().__init__()
        n = robot.n_cables
        self._n, self._h = n, period
        self._rho = robot.spool_radius
        self._ports = {
            name: self.DeclareVectorInputPort(name, size)
            for name, size in (
                ("torque", n),
                ("feedforward_torque", n),
                ("feedforward_tensions", n),
                ("measured_spool_state", 2 * n),
                ("desired_spool_state", 2 * n),
            )
        }
        # state: correction (n), previous theta_m (n), jitter variance (n), counters (3n), times (4n), started (1)
        self._size = 11 * n + 1
        self._x = self.DeclareDiscreteState(self._size)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("any_fault", 1, self._calc_any, prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "detection_times", 4 * n, self._calc_times, prerequisites_of_calc={self.xd_ticket()}
        )

    def initial_state(self, theta0: np.ndarray) -> np.ndarray:
        n = self._n
        x = np.zeros(self._size)
        x[n : 2 * n] = theta0
        x[6 * n : 10 * n] = np.inf
        return x

    def _update(self, context, discrete_state) -> None:
        n, h = self._n, self._h
        s = context.get_discrete_state(self._x).get_value().copy()
        ev = {k: p.Eval(context) for k, p in self._ports.items()}
        t = context.get_time()
        theta_m = ev["measured_spool_state"][:n]
        theta_d, theta_d_dot = ev["desired_spool_state"][:n], ev["desired_spool_state"][n:]
        f_ff = ev["feedforward_tensions"]
        correction = (ev["torque"] - ev["feedforward_torque"]) / self._rho
        s[:n] += h / CORRECTION_TAU * (correction - s[:n])
        started = s[-1] > 0.5
        step = theta_m - s[n : 2 * n] - theta_d_dot * h if started else np.zeros(n)
        s[n : 2 * n] = theta_m
        s[-1] = 1.0
        slip = np.abs(step) > SLIP_RAD
        clipped = np.where(slip, 0.0, step)
        s[2 * n : 3 * n] += h / JITTER_TAU * (clipped**2 - s[2 * n : 3 * n])
        counters = s[3 * n : 6 * n].reshape(3, n)
        counters[0] = np.where(s[:n] < -np.maximum(BREAK_FRACTION * f_ff, 1.0), counters[0] + 1, 0)
        overloaded = (np.abs(theta_d - theta_m) > SATURATION_RAD) | (s[:n] > np.maximum(f_ff, 2.0))
        counters[1] = np.where(overloaded, counters[1] + 1, 0)
        counters[2] = np.where(s[2 * n : 3 * n] > NOISE_RAD**2, counters[2] + 1, 0)
        s[3 * n : 6 * n] = counters.ravel()
        times = s[6 * n : 10 * n].reshape(4, n)  # rows: KINDS order
        detected = {
            "cable_break": counters[0] >= BREAK_SAMPLES,
            "winch_saturation": counters[1] >= SATURATION_SAMPLES,
            "encoder_slip": slip,
            "encoder_noise": counters[2] >= NOISE_SAMPLES,
        }
        explained = bool(np.isfinite(times[KINDS.index("encoder_slip")]).any() or slip.any())
        for row, kind in enumerate(KINDS):
            if kind != "encoder_slip" and explained:
                continue  # after a slip, the other rules' alarms are its consequences
            times[row] = np.where(detected[kind] & ~np.isfinite(times[row]), t, times[row])
        s[6 * n : 10 * n] = times.ravel()
        discrete_state.set_value(self._x, s)

    def _calc_any(self, context, output: BasicVector) -> None:
        times = context.get_discrete_state(self._x).get_value()[6 * self._n : 10 * self._n]
        output.SetFromVector([float(np.isfinite(times).any())])

    def _calc_times(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x).get_value()[6 * self._n : 10 * self._n])


class Supervisor(LeafSystem):
    """Passes the plan and its feed-forward through until a fault is detected, then stops the robot.

    On the first ``fault`` > 0.5 it freezes the planned pose (or lengths) with
    zero velocity, and the feed-forward: the robot holds. If the fault is a
    cable break and the remaining cables cannot hold the platform statically
    where it is (:func:`cdpr_drake.workspace.cable_failure_margins` < 0), a
    task-space plan instead lowers the platform at ``lower_speed`` to
    ``floor_z`` and holds it there.

    Input ports: plan (m: [pose; pose_dot] or [l; l_dot]), feedforward_tensions (n),
    feedforward_torques (n), fault (1), detection_times (4n, the monitor's).
    Output ports: the same three, after a fault held (or lowering); stopped_at (1),
    the stop time (inf while running); action (1): 0 running, 1 holding, 2 lowering.
    """

    def __init__(
        self, plan_size: int, n: int, period: float, robot: CableRobot | None = None, lower_speed: float = 0.01
    ) -> None:
        super().__init__()
        self._m, self._n = plan_size, n
        self._robot = robot
        self._speed = lower_speed
        if robot is not None:
            half = 0.5 * (robot.platform_box[1, 2] - robot.platform_box[0, 2])
            self._floor = float(robot.frame_box[0, 2] + half + 0.01)
        self._plan = self.DeclareVectorInputPort("plan", plan_size)
        self._ff_f = self.DeclareVectorInputPort("feedforward_tensions", n)
        self._ff_t = self.DeclareVectorInputPort("feedforward_torques", n)
        self._fault = self.DeclareVectorInputPort("fault", 1)
        self._times = self.DeclareVectorInputPort("detection_times", 4 * n)
        # state: held plan (m), tensions (n), torques (n), stop time, action
        self._x = self.DeclareDiscreteState(np.r_[np.zeros(plan_size + 2 * n), np.inf, 0.0])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("plan", plan_size, self._calc_plan)
        self.DeclareVectorOutputPort("feedforward_tensions", n, self._calc_f)
        self.DeclareVectorOutputPort("feedforward_torques", n, self._calc_t)
        self.DeclareVectorOutputPort("stopped_at", 1, self._calc_stop, prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("action", 1, self._calc_action, prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state) -> None:
        s = context.get_discrete_state(self._x).get_value()
        if np.isfinite(s[-2]) or self._fault.Eval(context)[0] < 0.5:
            return
        plan = self._plan.Eval(context).copy()
        plan[self._m // 2 :] = 0.0  # hold: zero velocity
        action = 1.0
        broken = np.flatnonzero(np.isfinite(self._times.Eval(context)[: self._n]))
        if broken.size and self._robot is not None and self._m == 12:
            from cdpr_drake.workspace import cable_failure_margins

            if cable_failure_margins(self._robot, plan[:6][None])[broken[0], 0] < 0:
                action = 2.0  # the remaining cables cannot hold it here: lower it
        discrete_state.set_value(
            self._x, np.r_[plan, self._ff_f.Eval(context), self._ff_t.Eval(context), context.get_time(), action]
        )

    def _held(self, context) -> np.ndarray | None:
        s = context.get_discrete_state(self._x).get_value()
        return s if np.isfinite(s[-2]) else None

    def _calc_plan(self, context, output: BasicVector) -> None:
        s = self._held(context)
        if s is None:
            output.SetFromVector(self._plan.Eval(context))
            return
        plan = s[: self._m].copy()
        if s[-1] == 2.0:
            z0 = plan[2]
            z = max(self._floor, z0 - self._speed * (context.get_time() - s[-2]))
            plan[2] = min(z, z0)
            plan[8] = -self._speed if z > self._floor else 0.0
        output.SetFromVector(plan)

    def _calc_f(self, context, output: BasicVector) -> None:
        s = self._held(context)
        output.SetFromVector(self._ff_f.Eval(context) if s is None else s[self._m : self._m + self._n])

    def _calc_t(self, context, output: BasicVector) -> None:
        s = self._held(context)
        output.SetFromVector(self._ff_t.Eval(context) if s is None else s[self._m + self._n : self._m + 2 * self._n])

    def _calc_stop(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x).get_value()[-2:-1])

    def _calc_action(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x).get_value()[-1:])
