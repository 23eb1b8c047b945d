"""TeleopCommand: a pose target (Meshcat sliders) turned into a smooth, feasible reference."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import LeafSystem

from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics.tensions import tension_distribution
from cdpr_drake.statics.workspace import capacity_margin, pose_inside_frame


class TeleopCommand(LeafSystem):
    """Follows a target pose with a critically damped second-order filter, if the robot can hold it.

    A target outside the wrench-feasible workspace (no tensions within limits
    hold it against gravity) or outside the frame is refused: the reference
    stays at the last accepted target, the ``refusals`` port reports it and
    the target marker in Meshcat turns red.

    Args:
        robot: the robot; pose0 (6,): the default reference (default: home).

    Input port:
        target_pose (abstract RigidTransform): X_WP wanted, e.g. MeshcatPoseSliders' output.
    Output ports:
        desired_pose (12): the filtered [pose; pose_dot] for the IK system.
        feedforward_tensions (n), feedforward_torque (n): the QP tensions at the
            reference (updated every ``statics_period``) and rho f.
        target_feasible (1): 1 while the latest target is accepted.
        refusals (8): [count, time of the last refusal (s), its target (6)], count 0: none.
    State: discrete groups named as the ports, and ``target`` (the accepted
    target), ``latest`` (the latest target received), ``steps``.
    """

    def __init__(
        self,
        robot: CableRobot,
        period: float = 1e-3,
        bandwidth_hz: float = 1.5,
        statics_period: float = 0.02,
        meshcat=None,
        pose0: np.ndarray | None = None,
    ) -> None:
        super().__init__()
        self._robot = robot
        self._period = period
        self._omega = 2 * np.pi * bandwidth_hz
        self._every = max(1, int(round(statics_period / period)))
        self._meshcat = meshcat
        pose0 = robot.home_pose if pose0 is None else np.asarray(pose0, float)
        f0 = tension_distribution(robot, pose0, method="qp").tensions
        self._target_port = self.DeclareAbstractInputPort("target_pose", AbstractValue.Make(RigidTransform()))
        self._g = {
            name: self.DeclareDiscreteState(np.asarray(value, float))
            for name, value in (
                ("desired_pose", np.r_[pose0, np.zeros(6)]),
                ("target", pose0),
                ("latest", np.full(6, np.nan)),
                ("target_feasible", [1.0]),
                ("steps", [0.0]),
                ("feedforward_tensions", f0),
                ("feedforward_torque", robot.spool_radius * f0),
                ("refusals", np.r_[0.0, np.nan, np.full(6, np.nan)]),
            )
        }
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        for name in ("desired_pose", "feedforward_tensions", "feedforward_torque", "target_feasible", "refusals"):
            self.DeclareStateOutputPort(name, self._g[name])
        if meshcat is not None:
            meshcat.SetObject("/teleop/target", Sphere(0.006), Rgba(0.1, 0.8, 0.2, 0.8))
            self.DeclarePeriodicPublishEvent(0.1, 0.0, self._draw_target)

    def _feasible(self, pose: np.ndarray) -> bool:
        margin, _ = capacity_margin(self._robot, pose[None])
        return bool(margin[0] >= 0 and pose_inside_frame(self._robot, pose[None])[0])

    def _get(self, context, name: str) -> np.ndarray:
        return context.get_discrete_state(self._g[name]).get_value()

    def _update(self, context, discrete_state) -> None:
        g = self._g
        X = self._target_port.Eval(context)
        target = np.r_[X.translation(), RollPitchYaw(X.rotation()).vector()]
        accepted = self._get(context, "target")
        latest = self._get(context, "latest")
        if not np.all(np.abs(target - latest) <= 1e-12):  # a new target (NaN: the first)
            discrete_state.set_value(g["latest"], target)
            if self._feasible(target):
                accepted = target
                discrete_state.set_value(g["target"], target)
                discrete_state.set_value(g["target_feasible"], [1.0])
            else:
                count = self._get(context, "refusals")[0] + 1
                discrete_state.set_value(g["refusals"], np.r_[count, context.get_time(), target])
                discrete_state.set_value(g["target_feasible"], [0.0])
        s = self._get(context, "desired_pose")
        w, h = self._omega, self._period
        acc = w * w * (accepted - s[:6]) - 2 * w * s[6:]
        rate = s[6:] + h * acc
        pose = s[:6] + h * rate
        discrete_state.set_value(g["desired_pose"], np.r_[pose, rate])
        steps = self._get(context, "steps")[0] + 1
        discrete_state.set_value(g["steps"], [steps])
        if int(steps) % self._every == 0:
            result = tension_distribution(self._robot, pose, method="qp", compute_violation=False)
            if result.feasible:
                discrete_state.set_value(g["feedforward_tensions"], result.tensions)
                discrete_state.set_value(g["feedforward_torque"], self._robot.spool_radius * result.tensions)

    def _draw_target(self, context) -> None:
        latest = self._get(context, "latest")
        target = latest if np.all(np.isfinite(latest)) else self._get(context, "target")
        self._meshcat.SetTransform("/teleop/target", RigidTransform(target[:3]))
        ok = self._get(context, "target_feasible")[0] > 0.5
        color = (0.1, 0.8, 0.2, 0.8) if ok else (0.9, 0.1, 0.1, 0.9)
        self._meshcat.SetProperty("/teleop/target", "color", list(Rgba(*color).rgba))


def refusal_message(refusals: np.ndarray) -> str:
    """The warning for a ``refusals`` port value (8,): the last refused target, in words."""
    target = refusals[2:]
    return (
        f"teleop: target xyz {np.round(target[:3], 4).tolist()} m, rpy "
        f"{np.round(np.rad2deg(target[3:]), 2).tolist()} deg is outside the wrench-feasible "
        "workspace; holding the last feasible target"
    )
