"""Everything Meshcat: the server, the camera, boxes and point clouds, and the drawing LeafSystems.

| name                     | what it draws                                                   |
|--------------------------|-----------------------------------------------------------------|
| CableVisualizer          | each cable from pulley to platform, coloured by tension; spools |
| CarriedBrickVisualizer   | the gripper's tool and the brick it holds                       |
| add_box, box_pose        | a box (a laid brick, a mortar bead, the feeder), at a time      |
| workspace_point_cloud    | workspace points coloured by capacity margin                    |
| make_meshcat, frame_the_robot, serve_until_interrupted | the server and the camera        |
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Cylinder, Meshcat, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from cdpr_drake.cables.winch_law import PLATFORM_STATE_SIZE, rotation_from_quaternion
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.views.meshcat_scene import (
    BRICK_RGBA,
    CARRIED_PATH,
    MARK_RGBA,
    SLACK_RGBA,
    SPOOL_RGBA,
    TOOL_PATH,
    TOOL_RGBA,
    tension_colors,
)


def _platform_pose(x: np.ndarray, R: np.ndarray) -> RigidTransform:
    rotation_from_quaternion(x[0], x[1], x[2], x[3], R)
    return RigidTransform(RotationMatrix(R.copy()), x[4:7])


class CableVisualizer(LeafSystem):
    """Draws the cables and the winch spools in Meshcat at ``fps`` frames per second (and into a recording).

    Each cable is a unit cylinder along z at ``/cables/<name>``, posed and
    scaled to its length; slack cables turn grey. Each spool is a drum at
    ``/winches/<name>`` beside its pulley, outwards from the frame's centre,
    turned by its angle (a mark shows the turning), at a third of the frame rate.

    Input ports:
        plant_state (13): the platform's [q_WP; p_WPo; w_WP; v_WPo].
        tensions (n): cable tensions (N).
        spool_state (2n): [theta; theta_dot] (rad, rad/s).
    """

    def __init__(
        self, meshcat: Meshcat, robot: CableRobot, fps: float = 30.0, radius: float | None = None, record: bool = False
    ) -> None:
        super().__init__()
        self._meshcat = meshcat
        self._robot = robot
        self._record = record
        n = robot.n_cables
        size = float(np.max(robot.frame_box[1] - robot.frame_box[0]))
        self._radius = radius or 0.0025 * size
        self._state_port = self.DeclareVectorInputPort("plant_state", PLATFORM_STATE_SIZE)
        self._tension_port = self.DeclareVectorInputPort("tensions", n)
        self._spool_port = self.DeclareVectorInputPort("spool_state", 2 * n)
        self.DeclarePeriodicPublishEvent(1.0 / fps, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        # The spools turn slowly (a few rad/s at most): a third of the frame rate draws them smoothly.
        self.DeclarePeriodicPublishEvent(3.0 / fps, 0.0, self._publish_spools)
        self.DeclareInitializationPublishEvent(self._publish_spools)
        self._paths = [f"/cables/{name}" for name in robot.cable_names]
        for path in self._paths:
            meshcat.SetObject(path, Cylinder(self._radius, 1.0), Rgba(*SLACK_RGBA))
        # The spools: drum axes horizontal, pointing away from the frame's centre.
        beam = min(float(np.min(robot.frame_box[1] - robot.frame_box[0])) / 15, 0.1)
        centre = robot.frame_box.mean(axis=0)
        self._spool_paths, self._R_WS, self._p_WS = [], [], []
        for i, name in enumerate(robot.cable_names):
            out = robot.frame_anchors[i] - centre
            out[2] = 0.0
            out = out / max(np.linalg.norm(out), 1e-12)
            self._R_WS.append(
                RotationMatrix.MakeZRotation(np.arctan2(out[1], out[0])) @ RotationMatrix.MakeYRotation(np.pi / 2)
            )
            self._p_WS.append(robot.frame_anchors[i] + out * 4 * beam)
            rho = float(robot.spool_radius[i])
            path = f"/winches/{name}"
            meshcat.SetObject(f"{path}/drum", Cylinder(rho, 1.5 * beam), Rgba(*SPOOL_RGBA))
            meshcat.SetTransform(f"{path}/drum", RigidTransform(RotationMatrix.MakeXRotation(np.pi / 2)))
            meshcat.SetObject(f"{path}/mark", Box(0.4 * rho, 0.4 * rho, 1.6 * beam), Rgba(*MARK_RGBA))
            meshcat.SetTransform(f"{path}/mark", RigidTransform([rho, 0.0, 0.0]))
            self._spool_paths.append(path)

    def _publish(self, context) -> None:
        x = self._state_port.Eval(context)
        tensions = self._tension_port.Eval(context)
        robot = self._robot
        R = np.empty((3, 3))
        rotation_from_quaternion(x[0], x[1], x[2], x[3], R)
        B = np.ascontiguousarray(x[4:7] + robot.platform_anchors @ R.T)
        t = context.get_time() if self._record else None
        # Every cable's frame at once: a unit cylinder along z, scaled to its length.
        R_WC, p_WC, length = cable_frames(robot.frame_anchors, B)
        colors = tension_colors(tensions, robot.f_min, robot.f_max).tolist()
        lengths = length.tolist()
        meshcat = self._meshcat
        for i, path in enumerate(self._paths):
            meshcat.SetTransform(path, RigidTransform(RotationMatrix(R_WC[i]), p_WC[i]), t)
            meshcat.SetProperty(path, "scale", [1.0, 1.0, lengths[i]], t)
            meshcat.SetProperty(path, "color", colors[i], t)

    def _publish_spools(self, context) -> None:
        theta = self._spool_port.Eval(context)
        t = context.get_time() if self._record else None
        for i, path in enumerate(self._spool_paths):
            R_WS = self._R_WS[i] @ RotationMatrix.MakeZRotation(theta[i])
            self._meshcat.SetTransform(path, RigidTransform(R_WS, self._p_WS[i]), t)


@njit(cache=True, nogil=True)
def cable_frames(U: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For segments U_i B_i (n, 3): R_WC (n, 3, 3) with z along the segment, midpoints (n, 3), lengths (n,)."""
    n = U.shape[0]
    R, mid, length = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty(n)
    for i in range(n):
        d = B[i] - U[i]
        length[i] = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        z = d / max(length[i], 1e-12)
        # x = helper x z with helper e_x, or e_y when z is near e_x; y = z x x.
        x = np.array([0.0, -z[2], z[1]]) if abs(z[0]) < 0.9 else np.array([z[2], 0.0, -z[0]])
        x /= math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
        y = np.array([z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]])
        for r in range(3):
            R[i, r, 0], R[i, r, 1], R[i, r, 2] = x[r], y[r], z[r]
            mid[i, r] = (U[i, r] + B[i, r]) / 2
    return R, mid, length


class CarriedBrickVisualizer(LeafSystem):
    """Draws the gripper's tool and brick (at X_WP X_PB), ``fps`` times a second (and into a recording).

    Input ports:
        plant_state (13): the platform's state.
        held_brick (abstract :class:`cdpr_drake.systems.bricks.HeldBrick`): the
            gripper's output (size None: nothing held).
    The tool is a rod of ``tool_length`` (m) hanging from ``p_PoTool_P`` (3,), the
    centre of the platform's bottom face.
    """

    def __init__(
        self, meshcat: Meshcat, fps: float, record: bool, tool_length: float, p_PoTool_P: np.ndarray, held_value
    ) -> None:
        super().__init__()
        self._meshcat, self._record = meshcat, record
        self._state_port = self.DeclareVectorInputPort("plant_state", PLATFORM_STATE_SIZE)
        self._held_port = self.DeclareAbstractInputPort("held_brick", AbstractValue.Make(held_value))
        self.DeclarePeriodicPublishEvent(1.0 / fps, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        meshcat.SetObject(CARRIED_PATH, Box(1.0, 1.0, 1.0), Rgba(*BRICK_RGBA))
        meshcat.SetObject(TOOL_PATH, Cylinder(0.003, tool_length), Rgba(*TOOL_RGBA))
        self._X_PT = RigidTransform(np.asarray(p_PoTool_P, float) - [0.0, 0.0, tool_length / 2])

    def _publish(self, context) -> None:
        t = context.get_time() if self._record else None
        X_WP = _platform_pose(self._state_port.Eval(context), np.empty((3, 3)))
        self._meshcat.SetTransform(TOOL_PATH, X_WP @ self._X_PT, t)
        held = self._held_port.Eval(context)
        if held.size is None:
            self._meshcat.SetProperty(CARRIED_PATH, "visible", False, t)
            return
        self._meshcat.SetTransform(CARRIED_PATH, X_WP @ held.X_PB, t)
        self._meshcat.SetProperty(CARRIED_PATH, "scale", list(held.size), t)
        self._meshcat.SetProperty(CARRIED_PATH, "visible", True, t)
