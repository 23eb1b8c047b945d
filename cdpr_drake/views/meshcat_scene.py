"""Meshcat scenes without systems: the server, the camera, colours, boxes and the workspace's point cloud.

The LeafSystems that draw a running simulation (:mod:`cdpr_drake.systems.visualization`) and the
commands that write or serve a scene use these; nothing here is a System or builds a Diagram.
"""

from __future__ import annotations

import logging
import time

import matplotlib
import numpy as np
from pydrake.geometry import Box, Meshcat, MeshcatParams, Rgba
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.perception import BaseField, Fields, PointCloud

from cdpr_drake.common.errors import HostError
from cdpr_drake.common.hosts import listen_host
from cdpr_drake.model.robot import CableRobot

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
    params.host = listen_host(host, "Meshcat's host")  # a malformed or foreign address is one error first
    try:
        return Meshcat(params)
    except RuntimeError as e:  # "Meshcat failed to open a websocket port": every port in its range taken
        raise HostError(f"Meshcat could not listen on {host!r}: {str(e).splitlines()[0][:120]}") from None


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
