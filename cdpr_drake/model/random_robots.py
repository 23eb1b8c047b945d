"""Random cable robots for studies and tests: spatial or suspended, any size.

A robot that was not designed with the code is the test of a claim such as
"FK returns the pose": :func:`random_robot` draws one, deterministically from
a numpy Generator.
"""

from __future__ import annotations

import numpy as np

from cdpr_drake.model.robot import GRAVITY_W, CableRobot

KINDS = ("spatial", "suspended")


MIN_SIZE, MAX_SIZE = 0.01, 400.0
"""The frame sizes (m) whose random robots stay inside the robot file's ranges: a frame beyond ~450 m
gives a rotor inertia, from ~700 m an f_max and from 707 m a mass (2 size^2 kg) beyond them."""


def random_robot(
    rng: np.random.Generator,
    n_cables: int = 8,
    size: float = 1.0,
    kind: str = "spatial",
    pulleys: bool = False,
) -> CableRobot:
    """A random ``n_cables`` robot on a frame ``size`` m long, with W at the centre of its floor.

    Frame: ``size`` x (0.6..1) ``size`` x (0.3..0.8) ``size`` (x, y, z). The
    platform is a box of 5 to 15 % of ``size``; each cable goes to a random
    point near a corner of it. Spatial: half the frame anchors near the top
    (the upper 15 % of the frame), the rest anywhere in the frame, platform
    anchors on both faces. Suspended: every frame anchor in the upper 10 % of
    the frame, platform anchors on its top face. Mass 2 (size / m)^2 kg,
    tensions from 1 % to 20 times the platform's weight. ``pulleys``: swivel
    pulleys of radius 1 % of ``size`` about z.
    """
    if kind not in KINDS:
        raise ValueError(f"kind: choose from {', '.join(KINDS)}; got {kind!r}")
    if not 6 <= n_cables <= 64 or not MIN_SIZE <= size <= MAX_SIZE:
        raise ValueError(
            f"random_robot: 6 to 64 cables and a size in [{MIN_SIZE:g}, {MAX_SIZE:g}] m, got {n_cables} and {size:g}"
        )
    extent = size * np.array([1.0, rng.uniform(0.6, 1.0), rng.uniform(0.3, 0.8)])
    lo, hi = np.array([-extent[0] / 2, -extent[1] / 2, 0.0]), np.array([extent[0] / 2, extent[1] / 2, extent[2]])
    U = rng.uniform(lo, hi, (n_cables, 3))
    half = (n_cables + 1) // 2
    top_band = 0.10 if kind == "suspended" else 0.15
    rows = slice(None) if kind == "suspended" else slice(0, half)
    U[rows, 2] = rng.uniform((1 - top_band) * extent[2], extent[2], U[rows, 2].shape)
    platform = size * rng.uniform(0.05, 0.15) * np.array([1.0, rng.uniform(0.6, 1.0), rng.uniform(0.4, 1.0)])
    corners = np.array([[sx, sy, sz] for sz in (1, -1) for sx in (1, -1) for sy in (1, -1)], float)
    corner = np.arange(n_cables) % 8
    if kind == "suspended":
        corner = np.arange(n_cables) % 4  # the top face only
    S = corners[corner] * platform / 2 * rng.uniform(0.7, 1.0, (n_cables, 3))
    S[:, 2] = corners[corner, 2] * platform[2] / 2
    mass = 2.0 * size**2
    weight = mass * float(np.linalg.norm(GRAVITY_W))
    z_home = 0.5 * extent[2] if kind == "spatial" else 0.4 * extent[2]
    return CableRobot(
        U,
        S,
        f_min=0.01 * weight,
        f_max=20.0 * weight,
        length_max=4.0 * size,
        mass=mass,
        frame_box=[lo, hi],
        platform_box=[-platform / 2, platform / 2],
        home_pose=[0.0, 0.0, z_home, 0.0, 0.0, 0.0],
        name=f"random_{kind}_{n_cables}",
        pulley_radii=0.01 * size if pulleys else 0.0,
        pulley_axes=np.tile([0.0, 0.0, 1.0], (n_cables, 1)),
    )


IRREGULAR_SIZES = (0.5, 4.0)
"""The frame sizes (m) :func:`irregular_robot` draws from (log-uniform)."""


def irregular_robot(rng: np.random.Generator, n_cables: int | None = None, size: float | None = None) -> CableRobot:
    """An irregular robot, as a user's own may be: frame anchors scattered in a box, platform anchors
    scattered in an irregular platform, 7 to 12 cables (``n_cables``), a 0.5 to 4 m frame (``size``),
    1 to 10 kg, tensions from 5 % to 25 times the platform's weight.

    Frame: ``size`` x (0.6..1) ``size`` x (0.5..1) ``size``, W at the centre of its floor; every anchor
    anywhere in it, but half of them (drawn at random) in its upper half, so that some can hold the
    platform up. Platform: a box of 4 to 12 % of ``size`` with sides in (0.5..1) and (0.3..1) of its
    length, each anchor anywhere in it. Home at the frame's centre, level. Nothing guarantees that the
    cables hold it anywhere: a caller that needs a robot that does draws again
    (:func:`cdpr_drake.planning.trajectories.holding_pose`).
    """
    n = int(rng.integers(7, 13)) if n_cables is None else int(n_cables)
    size = float(np.exp(rng.uniform(*np.log(IRREGULAR_SIZES)))) if size is None else float(size)
    if not 6 <= n <= 64 or not MIN_SIZE <= size <= MAX_SIZE:
        raise ValueError(
            f"irregular_robot: 6 to 64 cables and a size in [{MIN_SIZE:g}, {MAX_SIZE:g}] m, got {n}, {size:g}"
        )
    extent = size * np.array([1.0, rng.uniform(0.6, 1.0), rng.uniform(0.5, 1.0)])
    lo, hi = np.array([-extent[0] / 2, -extent[1] / 2, 0.0]), np.array([extent[0] / 2, extent[1] / 2, extent[2]])
    U = rng.uniform(lo, hi, (n, 3))
    upper = rng.choice(n, (n + 1) // 2, replace=False)
    U[upper, 2] = rng.uniform(0.5 * extent[2], extent[2], upper.size)
    platform = size * rng.uniform(0.04, 0.12) * np.array([1.0, rng.uniform(0.5, 1.0), rng.uniform(0.3, 1.0)])
    S = rng.uniform(-platform / 2, platform / 2, (n, 3))
    mass = float(rng.uniform(1.0, 10.0))
    weight = mass * float(np.linalg.norm(GRAVITY_W))
    return CableRobot(
        U,
        S,
        f_min=0.05 * weight,
        f_max=25.0 * weight,
        length_max=4.0 * size,
        mass=mass,
        frame_box=[lo, hi],
        platform_box=[-platform / 2, platform / 2],
        home_pose=[0.0, 0.0, 0.5 * extent[2], 0.0, 0.0, 0.0],
        name=f"irregular_{n}",
    )
