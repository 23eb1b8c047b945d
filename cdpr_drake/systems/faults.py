"""Fault detection and the supervisor that stops the robot.

The faults themselves are injected where they happen, by
:class:`cdpr_drake.systems.winches.Winches` (its constructor takes the
schedule): broken cables, lowered torque limits, slipping and noisy encoders.

| system        | role                                                                  |
|---------------|-----------------------------------------------------------------------|
| FaultMonitor  | detects faults from commanded torque, feed-forward and encoder reads   |
| Supervisor    | passes the plan through; on the first detection holds, or lowers the  |
|               | platform when the remaining cables cannot hold it                     |
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.fault_schedule import KINDS
from cdpr_drake.statics.workspace import cable_failure_margins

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
    per kind (rows in :data:`cdpr_drake.settings.fault_schedule.KINDS` order) and cable, inf if none.
    """

    def __init__(self, robot: CableRobot, period: float, theta0: np.ndarray) -> None:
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
        # Named state groups; ``previous_reading`` starts at the spools' default angles theta0 (n,).
        self._groups = {
            name: self.DeclareDiscreteState(np.asarray(value, float))
            for name, value in (
                ("correction", np.zeros(n)),  # filtered tension correction e (N)
                ("previous_reading", theta0),  # the last encoder sample (rad)
                ("jitter", np.zeros(n)),  # filtered variance of the reading's step about the plan (rad^2)
                ("counters", np.zeros(3 * n)),  # samples over threshold: break, saturation, noise
                ("detection_times", np.full(4 * n, np.inf)),  # rows in KINDS order (s)
                ("started", [0.0]),
            )
        }
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("any_fault", 1, self._calc_any, prerequisites_of_calc={self.xd_ticket()})
        self.DeclareStateOutputPort("detection_times", self._groups["detection_times"])

    def _update(self, context, discrete_state) -> None:
        n, h, g = self._n, self._h, self._groups
        state = {name: context.get_discrete_state(index).get_value() for name, index in g.items()}
        ev = {k: p.Eval(context) for k, p in self._ports.items()}
        t = context.get_time()
        theta_m = ev["measured_spool_state"][:n]
        theta_d, theta_d_dot = ev["desired_spool_state"][:n], ev["desired_spool_state"][n:]
        f_ff = ev["feedforward_tensions"]
        raw = (ev["torque"] - ev["feedforward_torque"]) / self._rho
        correction = state["correction"] + h / CORRECTION_TAU * (raw - state["correction"])
        started = state["started"][0] > 0.5
        step = theta_m - state["previous_reading"] - theta_d_dot * h if started else np.zeros(n)
        slip = np.abs(step) > SLIP_RAD
        clipped = np.where(slip, 0.0, step)
        jitter = state["jitter"] + h / JITTER_TAU * (clipped**2 - state["jitter"])
        counters = state["counters"].reshape(3, n).copy()
        counters[0] = np.where(correction < -np.maximum(BREAK_FRACTION * f_ff, 1.0), counters[0] + 1, 0)
        overloaded = (np.abs(theta_d - theta_m) > SATURATION_RAD) | (correction > np.maximum(f_ff, 2.0))
        counters[1] = np.where(overloaded, counters[1] + 1, 0)
        counters[2] = np.where(jitter > NOISE_RAD**2, counters[2] + 1, 0)
        times = state["detection_times"].reshape(4, n).copy()  # rows: KINDS order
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
        for name, value in (
            ("correction", correction),
            ("previous_reading", theta_m),
            ("jitter", jitter),
            ("counters", counters.ravel()),
            ("detection_times", times.ravel()),
            ("started", [1.0]),
        ):
            discrete_state.set_value(g[name], value)

    def _calc_any(self, context, output: BasicVector) -> None:
        times = context.get_discrete_state(self._groups["detection_times"]).get_value()
        output.SetFromVector([float(np.isfinite(times).any())])


class Supervisor(LeafSystem):
    """Passes the plan and its feed-forward through until a fault is detected, then stops the robot.

    On the first ``fault`` > 0.5 it freezes the planned pose (or lengths) with
    zero velocity, and the feed-forward: the robot holds. If the fault is a
    cable break and the remaining cables cannot hold the platform statically
    where it is (:func:`cdpr_drake.statics.workspace.cable_failure_margins` < 0), a
    task-space plan instead lowers the platform at ``lower_speed`` to
    ``floor_z`` and holds it there.

    Input ports: plan (m: [pose; pose_dot] or [l; l_dot]), feedforward_tensions (n),
    feedforward_torque (n), fault (1), detection_times (4n, the monitor's).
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
        self._ff_t = self.DeclareVectorInputPort("feedforward_torque", n)
        self._fault = self.DeclareVectorInputPort("fault", 1)
        self._times = self.DeclareVectorInputPort("detection_times", 4 * n)
        # Named state groups: what is held after the stop, when it stopped and what it does.
        self._held_plan = self.DeclareDiscreteState(plan_size)
        self._held_tensions = self.DeclareDiscreteState(n)
        self._held_torques = self.DeclareDiscreteState(n)
        self._stopped_at = self.DeclareDiscreteState([np.inf])
        self._action = self.DeclareDiscreteState([0.0])  # 0 running, 1 holding, 2 lowering
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("plan", plan_size, self._calc_plan)
        self.DeclareVectorOutputPort("feedforward_tensions", n, self._calc_f)
        self.DeclareVectorOutputPort("feedforward_torque", n, self._calc_t)
        self.DeclareStateOutputPort("stopped_at", self._stopped_at)
        self.DeclareStateOutputPort("action", self._action)

    def _stopped(self, context) -> bool:
        return bool(np.isfinite(context.get_discrete_state(self._stopped_at).get_value()[0]))

    def _update(self, context, discrete_state) -> None:
        if self._stopped(context) or self._fault.Eval(context)[0] < 0.5:
            return
        plan = self._plan.Eval(context).copy()
        plan[self._m // 2 :] = 0.0  # hold: zero velocity
        action = 1.0
        broken = np.flatnonzero(np.isfinite(self._times.Eval(context)[: self._n]))
        if broken.size and self._robot is not None and self._m == 12:
            if cable_failure_margins(self._robot, plan[:6][None])[broken[0], 0] < 0:
                action = 2.0  # the remaining cables cannot hold it here: lower it
        discrete_state.set_value(self._held_plan, plan)
        discrete_state.set_value(self._held_tensions, self._ff_f.Eval(context))
        discrete_state.set_value(self._held_torques, self._ff_t.Eval(context))
        discrete_state.set_value(self._stopped_at, [context.get_time()])
        discrete_state.set_value(self._action, [action])

    def _calc_plan(self, context, output: BasicVector) -> None:
        if not self._stopped(context):
            output.SetFromVector(self._plan.Eval(context))
            return
        plan = context.get_discrete_state(self._held_plan).get_value().copy()
        if context.get_discrete_state(self._action).get_value()[0] == 2.0:
            t_stop = context.get_discrete_state(self._stopped_at).get_value()[0]
            z0 = plan[2]
            z = max(self._floor, z0 - self._speed * (context.get_time() - t_stop))
            plan[2] = min(z, z0)
            plan[8] = -self._speed if z > self._floor else 0.0
        output.SetFromVector(plan)

    def _calc_f(self, context, output: BasicVector) -> None:
        held = context.get_discrete_state(self._held_tensions).get_value()
        output.SetFromVector(held if self._stopped(context) else self._ff_f.Eval(context))

    def _calc_t(self, context, output: BasicVector) -> None:
        held = context.get_discrete_state(self._held_torques).get_value()
        output.SetFromVector(held if self._stopped(context) else self._ff_t.Eval(context))
