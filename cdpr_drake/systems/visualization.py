"""CableVisualizer: each cable a segment in Meshcat from its pulley to the platform, coloured by tension."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from cdpr_drake.cable_model import _quat_to_R
from cdpr_drake.robot import CableRobot

SLACK_RGBA = (0.55, 0.55, 0.55, 0.6)


def make_meshcat(host: str = "localhost") -> Meshcat:
    """A Meshcat server on ``host`` without Drake's "listening" log line.

    The commands print the URL themselves, and only when the server will be
    there to open (``simulate --meshcat``, ``teleop``); a server made only to
    record a scene into an HTML file stays quiet.
    """
    import logging

    from pydrake.geometry import MeshcatParams

    logging.getLogger("drake").setLevel(logging.WARNING)
    params = MeshcatParams()
    params.host = host
    return Meshcat(params)


def tension_color(tension: float, f_min: float, f_max: float) -> tuple[float, float, float, float]:
    """Blue at f_min through green to red at f_max; grey when slack (0 N)."""
    if tension <= 0.0:
        return SLACK_RGBA
    s = float(np.clip((tension - f_min) / max(f_max - f_min, 1e-12), 0.0, 1.0))
    return (s, 1.0 - abs(2 * s - 1), 1.0 - s, 1.0)


class CableVisualizer(LeafSystem):
    """Draws the cables in Meshcat at ``fps`` frames per second (and into a recording).

    Input ports:
        plant_state: the MultibodyPlant's [q; v].
        tensions (n): cable tensions (N).
    Each cable is a unit cylinder along z at ``/cables/<name>``, posed and
    scaled to its length; slack cables turn grey.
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
        self._state_port = self.DeclareVectorInputPort("plant_state", 2 * (6 + n) + 1)
        self._tension_port = self.DeclareVectorInputPort("tensions", n)
        self.DeclarePeriodicPublishEvent(1.0 / fps, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        self._paths = [f"/cables/{name}" for name in robot.cable_names]
        for path in self._paths:
            meshcat.SetObject(path, Cylinder(self._radius, 1.0), Rgba(*SLACK_RGBA))
        self._R = np.empty((3, 3))

    def _publish(self, context) -> None:
        x = self._state_port.Eval(context)
        tensions = self._tension_port.Eval(context)
        _quat_to_R(x[0], x[1], x[2], x[3], self._R)
        B = x[4:7] + self._robot.platform_anchors @ self._R.T
        t = context.get_time() if self._record else None
        robot = self._robot
        for i, path in enumerate(self._paths):
            U = robot.frame_anchors[i]
            d = B[i] - U
            length = float(np.linalg.norm(d))
            z = d / max(length, 1e-12)
            X = RigidTransform(_rotation_z_to(z), (U + B[i]) / 2)
            self._meshcat.SetTransform(path, X, t)
            self._meshcat.SetProperty(path, "scale", [1.0, 1.0, length], t)
            self._meshcat.SetProperty(
                path, "color", list(tension_color(tensions[i], robot.f_min[i], robot.f_max[i])), t
            )


def _rotation_z_to(z: np.ndarray) -> RotationMatrix:
    """A rotation whose z axis is the unit vector z."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RotationMatrix(np.c_[x, y, z])


def frame_the_robot(meshcat: Meshcat, robot: CableRobot) -> None:
    """Points Meshcat's camera at the robot's frame from above a corner; hides the axes triad and grid."""
    lo, hi = robot.frame_box
    centre, size = (lo + hi) / 2, float(np.max(hi - lo))
    meshcat.SetCameraPose(centre + size * np.array([0.75, -1.05, 0.65]), centre)
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetProperty("/Grid", "visible", False)
