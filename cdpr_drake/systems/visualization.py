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

import logging
import math
import time

import matplotlib
import numpy as np
from numba import njit
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatParams, Rgba
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import LeafSystem

from cdpr_drake.cable_model import PLATFORM_STATE_SIZE, rotation_from_quaternion
from cdpr_drake.robot import CableRobot

SLACK_RGBA = (0.55, 0.55, 0.55, 0.6)
SPOOL_RGBA = (0.2, 0.35, 0.7, 1.0)
MARK_RGBA = (0.15, 0.15, 0.15, 1.0)
BRICK_RGBA = (0.72, 0.3, 0.2, 1.0)
MORTAR_RGBA = (0.86, 0.80, 0.62, 1.0)  # sandy, told apart from the aluminium frame
FEEDER_RGBA = (0.35, 0.35, 0.38, 1.0)
TOOL_RGBA = (0.25, 0.25, 0.28, 1.0)
CARRIED_PATH = "/build/carried"
TOOL_PATH = "/build/tool"


def make_meshcat(host: str = "localhost") -> Meshcat:
    """A Meshcat server on ``host`` without Drake's "listening" log line.

    The commands print the URL themselves, and only when the server will be
    there to open (``simulate --meshcat``, ``teleop``); a server made only to
    record a scene into an HTML file stays quiet.
    """
    logging.getLogger("drake").setLevel(logging.WARNING)
    params = MeshcatParams()
    params.host = host
    return Meshcat(params)


def serve_until_interrupted(meshcat: Meshcat) -> None:
    """Keeps the Meshcat server up until Ctrl-C (or SIGTERM, SIGHUP), terminal or not."""
    print(f"Meshcat is serving the scene at {meshcat.web_url()}; press Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass


def frame_the_robot(meshcat: Meshcat, robot: CableRobot) -> None:
    """Points Meshcat's camera at the robot's frame from above a corner; hides the axes triad and grid."""
    lo, hi = robot.frame_box
    centre, size = (lo + hi) / 2, float(np.max(hi - lo))
    meshcat.SetCameraPose(centre + size * np.array([0.75, -1.05, 0.65]), centre)
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetProperty("/Grid", "visible", False)


def tension_color(tension: float, f_min: float, f_max: float) -> tuple[float, float, float, float]:
    """Blue at f_min through green to red at f_max; grey when slack (0 N)."""
    if tension <= 0.0:
        return SLACK_RGBA
    s = float(np.clip((tension - f_min) / max(f_max - f_min, 1e-12), 0.0, 1.0))
    return (s, 1.0 - abs(2 * s - 1), 1.0 - s, 1.0)


def tension_colors(tensions: np.ndarray, f_min: np.ndarray, f_max: np.ndarray) -> np.ndarray:
    """:func:`tension_color` of every cable at once: (n, 4) RGBA."""
    s = np.clip((tensions - f_min) / np.maximum(f_max - f_min, 1e-12), 0.0, 1.0)
    rgba = np.empty((s.size, 4))
    rgba[:, 0], rgba[:, 1], rgba[:, 2], rgba[:, 3] = s, 1.0 - np.abs(2 * s - 1), 1.0 - s, 1.0
    rgba[tensions <= 0.0] = SLACK_RGBA
    return rgba


def add_box(meshcat: Meshcat, path: str, size, X_W: RigidTransform, rgba, visible_from: float | None) -> None:
    """A box of ``size`` (3,) m at X_W; hidden until ``visible_from`` in a recording (None: shown now)."""
    meshcat.SetObject(path, Box(*size), Rgba(*rgba))
    meshcat.SetTransform(path, X_W)
    if visible_from is not None:
        meshcat.SetProperty(path, "visible", False, 0.0)
        meshcat.SetProperty(path, "visible", True, visible_from)


def box_pose(center, yaw: float) -> RigidTransform:
    """X_WB of a level box at ``center`` (3,) turned by ``yaw`` (rad) about z."""
    return RigidTransform(RollPitchYaw(0.0, 0.0, yaw), np.asarray(center, float))


def workspace_point_cloud(meshcat: Meshcat, result, path: str = "/workspace") -> None:
    """A workspace's points as a Meshcat point cloud coloured by capacity margin (viridis)."""

    mask = result.mask.ravel()
    pts = result.points[mask]
    margin = result.capacity_margin.ravel()[mask]
    cloud = PointCloud(pts.shape[0], Fields(BaseField.kXYZs | BaseField.kRGBs))
    cloud.mutable_xyzs()[:] = pts.T
    scale = (margin - margin.min()) / max(float(np.ptp(margin)), 1e-12) if pts.size else margin
    cloud.mutable_rgbs()[:] = (255 * matplotlib.colormaps["viridis"](scale)[:, :3].T).astype(np.uint8)
    cell = min(a[1] - a[0] for a in result.axes if a.size > 1)
    meshcat.SetObject(path, cloud, point_size=0.6 * cell)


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
