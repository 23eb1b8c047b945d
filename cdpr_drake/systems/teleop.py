"""TeleopCommand: a pose target (Meshcat sliders) turned into a smooth, feasible reference."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake.robot import CableRobot
from cdpr_drake.statics import tension_distribution
from cdpr_drake.workspace import capacity_margin, pose_inside_frame


class TeleopCommand(LeafSystem):
    """Follows a target pose with a critically damped second-order filter, if the robot can hold it.

    A target outside the wrench-feasible workspace (no tensions within limits
    hold it against gravity) or outside the frame is refused: the reference
    stays at the last accepted target, ``warnings`` records (time, target) and
    the target marker in Meshcat turns red.

    Input port:
        target_pose (abstract RigidTransform): X_WP wanted, e.g. MeshcatPoseSliders' output.
    Output ports:
        pose_trajectory (12): the filtered [pose; pose_dot] for the IK system.
        feedforward_tensions (n), feedforward_torques (n): the QP tensions at the
            reference (updated every ``statics_period``) and rho f.
        target_feasible (1): 1 while the latest target is accepted.
    """

    def __init__(
        self,
        robot: CableRobot,
        period: float = 1e-3,
        bandwidth_hz: float = 1.5,
        statics_period: float = 0.02,
        meshcat=None,
    ) -> None:
        super().__init__()
        n = robot.n_cables
        self._robot = robot
        self._period = period
        self._omega = 2 * np.pi * bandwidth_hz
        self._every = max(1, int(round(statics_period / period)))
        self._meshcat = meshcat
        self.warnings: list[tuple[float, np.ndarray]] = []
        self._last_target: np.ndarray | None = None
        self._target_port = self.DeclareAbstractInputPort("target_pose", AbstractValue.Make(RigidTransform()))
        # state: pose (6), pose rate (6), accepted target (6), feasible (1), step counter (1), tensions (n)
        self._x = self.DeclareDiscreteState(20 + n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("pose_trajectory", 12, self._calc_plan, prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "feedforward_tensions", n, self._calc_tensions, prerequisites_of_calc={self.xd_ticket()}
        )
        self.DeclareVectorOutputPort(
            "feedforward_torques", n, self._calc_torques, prerequisites_of_calc={self.xd_ticket()}
        )
        self.DeclareVectorOutputPort(
            "target_feasible", 1, self._calc_feasible, prerequisites_of_calc={self.xd_ticket()}
        )
        if meshcat is not None:
            from pydrake.geometry import Rgba, Sphere

            meshcat.SetObject("/teleop/target", Sphere(0.006), Rgba(0.1, 0.8, 0.2, 0.8))
            self.DeclarePeriodicPublishEvent(0.1, 0.0, self._draw_target)

    def initial_state(self, pose: np.ndarray) -> np.ndarray:
        f = tension_distribution(self._robot, pose, method="qp").tensions
        return np.r_[pose, np.zeros(6), pose, 1.0, 0.0, f]

    def _feasible(self, pose: np.ndarray) -> bool:
        margin, _ = capacity_margin(self._robot, pose[None])
        return bool(margin[0] >= 0 and pose_inside_frame(self._robot, pose[None])[0])

    def _update(self, context, discrete_state) -> None:
        s = context.get_discrete_state(self._x).get_value()
        new = s.copy()
        X = self._target_port.Eval(context)
        target = np.r_[X.translation(), RollPitchYaw(X.rotation()).vector()]
        if self._last_target is None or np.any(np.abs(target - self._last_target) > 1e-12):
            self._last_target = target
            if self._feasible(target):
                new[12:18], new[18] = target, 1.0
            else:
                new[18] = 0.0
                self.warnings.append((context.get_time(), target))
                print(
                    f"teleop: target xyz {np.round(target[:3], 4).tolist()} m, rpy "
                    f"{np.round(np.rad2deg(target[3:]), 2).tolist()} deg is outside the wrench-feasible "
                    "workspace; holding the last feasible target"
                )
        w, h = self._omega, self._period
        acc = w * w * (new[12:18] - s[:6]) - 2 * w * s[6:12]
        new[6:12] = s[6:12] + h * acc
        new[:6] = s[:6] + h * new[6:12]
        new[19] = s[19] + 1
        if int(new[19]) % self._every == 0:
            result = tension_distribution(self._robot, new[:6], method="qp", compute_violation=False)
            if result.feasible:
                new[20:] = result.tensions
        discrete_state.set_value(self._x, new)

    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._x).get_value()

    def _calc_plan(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._state(context)[:12])

    def _calc_tensions(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._state(context)[20:])

    def _calc_torques(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._robot.spool_radius * self._state(context)[20:])

    def _calc_feasible(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._state(context)[18:19])

    def _draw_target(self, context) -> None:
        from pydrake.geometry import Rgba

        s = self._state(context)
        target = self._last_target if self._last_target is not None else s[12:18]
        self._meshcat.SetTransform("/teleop/target", RigidTransform(target[:3]))
        color = (0.1, 0.8, 0.2, 0.8) if s[18] > 0.5 else (0.9, 0.1, 0.1, 0.9)
        self._meshcat.SetProperty("/teleop/target", "color", list(Rgba(*color).rgba))
