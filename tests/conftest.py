"""Shared fixtures: the CASPR reference models and random robots."""

from __future__ import annotations

import os

import numpy as np
import pytest

from cdpr_drake import CableRobot
from cdpr_drake.presets import caspr_reference_dir

CASPR_DIR = caspr_reference_dir()


@pytest.fixture
def caspr_dir() -> str:
    """The CASPR model folder; tests that need it skip with the reason when it is absent."""
    if not os.path.isdir(CASPR_DIR):
        pytest.skip(f"CASPR reference models not found at {CASPR_DIR} (they live in ../shared, beside the clone)")
    return CASPR_DIR


def random_robot(n: int, rng: np.random.Generator, pulleys: bool = False) -> CableRobot:
    """A random n-cable robot: anchors on a 1 m frame, a 0.1 m platform, home at the centre."""
    U = rng.uniform([-0.5, -0.5, 0.0], [0.5, 0.5, 1.0], (n, 3))
    U[: n // 2, 2] = rng.uniform(0.9, 1.0, n // 2)  # half the cables from above
    U[n // 2 :, 2] = rng.uniform(0.0, 0.1, n - n // 2)
    S = rng.uniform(-0.05, 0.05, (n, 3))
    kwargs = {}
    if pulleys:
        kwargs = dict(pulley_radii=rng.uniform(0.005, 0.02, n), pulley_axes=np.tile([0, 0, 1.0], (n, 1)))
    return CableRobot(U, S, home_pose=[0, 0, 0.5, 0, 0, 0], **kwargs)


def random_poses(robot: CableRobot, rng: np.random.Generator, count: int, dp: float, da: float) -> np.ndarray:
    """Poses within dp (m) and da (rad) of home, uniformly in each coordinate."""
    return robot.home_pose + rng.uniform(-1, 1, (count, 6)) * np.r_[np.full(3, dp), np.full(3, da)]
