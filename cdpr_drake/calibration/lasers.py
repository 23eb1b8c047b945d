"""Lasers on the platform reading their distance to a plane, and the calibration data they give.

A laser is a ray fixed in P: origin o_P and unit direction d_P. It reads the
distance along the ray to the plane {x : nu . x = c} (W):

    s = (c - nu . (p_WPo + R_WP o_P)) / (nu . R_WP d_P).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cdpr_drake.common.errors import CalibrationError
from cdpr_drake.kinematics.loop_closure import inverse_kinematics
from cdpr_drake.kinematics.pose import rotation_matrices
from cdpr_drake.model.robot import CableRobot

Laser = tuple[np.ndarray, np.ndarray]
Plane = tuple[np.ndarray, float]
BASE_PLANE: Plane = (np.array([0.0, 0.0, 1.0]), 0.0)


def check_lasers(lasers: Sequence[Laser]) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for i, laser in enumerate(lasers):
        try:
            o, d = (np.asarray(v, float) for v in laser)
        except (TypeError, ValueError):
            raise CalibrationError(f"laser {i}: expected (origin_P, direction_P), two 3-vectors") from None
        if o.shape != (3,) or d.shape != (3,) or not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
            raise CalibrationError(f"laser {i}: origin and direction must be finite 3-vectors")
        if np.linalg.norm(d) < 1e-12:
            raise CalibrationError(f"laser {i}: direction has zero length")
        out.append((o, d / np.linalg.norm(d)))
    if not out:
        raise CalibrationError("lasers: need at least one laser")
    return out


def check_plane(plane: Plane) -> tuple[np.ndarray, float]:
    nu = np.asarray(plane[0], float)
    if nu.shape != (3,) or np.linalg.norm(nu) < 1e-12 or not np.isfinite(plane[1]):
        raise CalibrationError("plane: expected (normal_W, offset) with a non-zero normal")
    return nu / np.linalg.norm(nu), float(plane[1])


def laser_readings(poses: np.ndarray, lasers: Sequence[Laser], plane: Plane) -> np.ndarray:
    """Distances (M, k) along each laser ray to the plane, at poses (M, 6)."""
    nu, c = check_plane(plane)
    R = rotation_matrices(np.atleast_2d(poses)[:, 3:])
    p = np.atleast_2d(poses)[:, :3]
    out = np.empty((p.shape[0], len(lasers)))
    for k, (o, d) in enumerate(check_lasers(lasers)):
        origin = p + R @ o
        direction = R @ d
        denom = direction @ nu
        if np.any(np.abs(denom) < 1e-9):
            raise CalibrationError(f"laser {k}: parallel to the plane at some pose; it never hits it")
        out[:, k] = (c - origin @ nu) / denom
    return out


def simulate_laser_measurements(
    true_robot: CableRobot,
    poses: np.ndarray,
    lasers: Sequence[Laser],
    plane: Plane = BASE_PLANE,
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
    length_offsets: np.ndarray | None = None,
    length_noise_std: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Calibration data of the true robot holding ``poses`` (M, 6): (encoder lengths (M, n), readings (M, k)).

    The robot holds each pose with every cable taut (tension control), so
    its cable lengths are the true robot's at the pose; the encoders read
    them less their zero offsets (``length_offsets``, true = read + offset),
    plus Gaussian noise of ``length_noise_std``; the lasers read their
    distances to the plane plus noise of ``noise_std`` (m). For the 3-DoF
    case pass poses of zero orientation.
    """
    poses = np.asarray(poses, float)
    if poses.ndim != 2 or poses.shape[1] != 6 or not np.all(np.isfinite(poses)):
        raise CalibrationError(f"poses: expected finite (M, 6), got shape {poses.shape}")
    rng = rng or np.random.default_rng()
    lengths = inverse_kinematics(true_robot, poses) - (0.0 if length_offsets is None else np.asarray(length_offsets))
    if length_noise_std > 0:
        lengths = lengths + rng.normal(0.0, length_noise_std, lengths.shape)
    readings = laser_readings(poses, lasers, plane) if len(lasers) else np.zeros((poses.shape[0], 0))
    if noise_std > 0:
        readings = readings + rng.normal(0.0, noise_std, readings.shape)
    return lengths, readings


def laser_rig(name: str, robot: CableRobot) -> list[Laser]:
    """Built-in laser rigs on the platform's bottom face: "one" (the paper's, straight down) or "three".

    "three": one laser at each of three bottom corners, tilted outwards by
    about 27 degrees in directions 120 degrees apart, so no two are parallel.
    """
    lo, hi = robot.platform_box
    z = lo[2]
    if name == "one":
        return [(np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, z]), np.array([0.0, 0.0, -1.0]))]
    if name == "three":
        corners = [np.array([hi[0], hi[1], z]), np.array([lo[0], hi[1], z]), np.array([lo[0], lo[1], z])]
        dirs = [np.array([0.5, 0.0, -1.0]), np.array([-0.25, 0.433, -1.0]), np.array([-0.25, -0.433, -1.0])]
        return [(c, d / np.linalg.norm(d)) for c, d in zip(corners, dirs, strict=True)]
    raise CalibrationError(f"laser rig: unknown {name!r}; choose one or three")


def random_laser_rig(
    robot: CableRobot, rng: np.random.Generator, count: int = 3, tilt_deg: tuple[float, float] = (10.0, 40.0)
) -> list[Laser]:
    """``count`` lasers at random points of the platform's bottom face, tilted from straight down by
    ``tilt_deg`` (uniform) in random azimuths: rigs the code was not designed around, for studies."""
    lo, hi = robot.platform_box
    rig = []
    for _ in range(count):
        origin = np.r_[rng.uniform(lo[:2], hi[:2]), lo[2]]
        tilt, azimuth = np.deg2rad(rng.uniform(*tilt_deg)), rng.uniform(0, 2 * np.pi)
        rig.append((origin, np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), -np.cos(tilt)])))
    return rig
