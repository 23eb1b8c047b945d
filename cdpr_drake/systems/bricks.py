"""Drawing a build in Meshcat: the brick in the gripper, laid bricks, mortar beads, the feeder.

The gripper's state (which brick it holds, and where in the platform frame)
changes at pick and release events between simulation steps; it lives in a
:class:`Gripper` the event handlers update, which
:class:`CarriedBrickVisualizer` reads when it draws. It only draws: the
dynamics of the carried brick are the platform's spatial inertia, set in the
plant's context.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, Rgba
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import LeafSystem

from cdpr_drake.cable_model import _quat_to_R

BRICK_RGBA = (0.72, 0.3, 0.2, 1.0)
MORTAR_RGBA = (0.86, 0.80, 0.62, 1.0)  # sandy, told apart from the aluminium frame
FEEDER_RGBA = (0.35, 0.35, 0.38, 1.0)
TOOL_RGBA = (0.25, 0.25, 0.28, 1.0)
CARRIED_PATH = "/build/carried"
TOOL_PATH = "/build/tool"


@dataclass
class Gripper:
    """The held brick: its size (3,) (m) and pose X_PB in the platform frame, or nothing (size None)."""

    size: np.ndarray | None = None
    X_PB: RigidTransform | None = None


def brick_path(layer: int, index: int) -> str:
    """Where a laid brick is drawn: layers counted from 1, as in bricks.csv."""
    return f"/build/bricks/layer{layer + 1}/{index:03d}"


class CarriedBrickVisualizer(LeafSystem):
    """Draws the gripper's tool and brick (at X_WP X_PB), ``fps`` times a second (and into a recording).

    Input port:
        plant_state: the MultibodyPlant's [q; v] (quaternion wxyz, position first).
    The tool is a rod of ``tool_length`` (m) hanging from ``p_PoTool_P`` (3,), the
    centre of the platform's bottom face.
    """

    def __init__(
        self,
        meshcat: Meshcat,
        gripper: Gripper,
        n_state: int,
        fps: float,
        record: bool,
        tool_length: float,
        p_PoTool_P: np.ndarray,
    ) -> None:
        super().__init__()
        self._meshcat, self._gripper, self._record = meshcat, gripper, record
        self._state_port = self.DeclareVectorInputPort("plant_state", n_state)
        self.DeclarePeriodicPublishEvent(1.0 / fps, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        meshcat.SetObject(CARRIED_PATH, Box(1.0, 1.0, 1.0), Rgba(*BRICK_RGBA))
        meshcat.SetObject(TOOL_PATH, Cylinder(0.003, tool_length), Rgba(*TOOL_RGBA))
        self._X_PT = RigidTransform(np.asarray(p_PoTool_P, float) - [0.0, 0.0, tool_length / 2])
        self._R = np.empty((3, 3))

    def _publish(self, context) -> None:
        t = context.get_time() if self._record else None
        x = self._state_port.Eval(context)
        _quat_to_R(x[0], x[1], x[2], x[3], self._R)
        X_WP = RigidTransform(RotationMatrix(self._R.copy()), x[4:7])
        self._meshcat.SetTransform(TOOL_PATH, X_WP @ self._X_PT, t)
        g = self._gripper
        if g.size is None or g.X_PB is None:
            self._meshcat.SetProperty(CARRIED_PATH, "visible", False, t)
            return
        X_WB = X_WP @ g.X_PB
        self._meshcat.SetTransform(CARRIED_PATH, X_WB, t)
        self._meshcat.SetProperty(CARRIED_PATH, "scale", list(g.size), t)
        self._meshcat.SetProperty(CARRIED_PATH, "visible", True, t)


def add_box(meshcat: Meshcat, path: str, size, X_W: RigidTransform, rgba, visible_from: float | None) -> None:
    """A box of ``size`` (3,) m at X_W; hidden until ``visible_from`` in a recording (None: shown now)."""
    meshcat.SetObject(path, Box(*size), Rgba(*rgba))
    meshcat.SetTransform(path, X_W)
    if visible_from is not None:
        meshcat.SetProperty(path, "visible", False, 0.0)
        meshcat.SetProperty(path, "visible", True, visible_from)


def box_pose(center, yaw: float) -> RigidTransform:
    return RigidTransform(RollPitchYaw(0.0, 0.0, yaw), np.asarray(center, float))
