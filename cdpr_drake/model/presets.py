"""Built-in robots: the paper's seed robot, its crossed variant, IPAnema 2, CoGiRo and ``building``.

The seed robot (docs/robots.md has the reasoning behind every number):
  * frame 660 x 480 x 300 mm (x, y, z), W at the centre of the frame's floor,
    z up; four 20 x 20 x 300 mm corner beams, a pulley at the top and the
    bottom of each, on the beam's centre line: U_i = (+-0.320, +-0.230, z)
    with z = 0.290 m (top) and 0.010 m (bottom);
  * end effector 60 x 46 x 41 mm (an extruder), P at its centre; each cable
    goes to the nearest platform corner, top to top, bottom to bottom;
  * 0.25 kg platform; 0.8 mm braided UHMWPE cable (EA about 20 kN); 10 mm
    spools on NEMA-17-class steppers (0.4 N m), tensions 2..60 N.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np

from cdpr_drake.model.robot_files import fields_from_caspr

FRAME_SIZE = np.array([0.660, 0.480, 0.300])
BEAM_WIDTH = 0.020
PLATFORM_SIZE = np.array([0.060, 0.046, 0.041])
PULLEY_Z = (0.290, 0.010)  # top, bottom pulley heights (m)

# Corner order, counter-clockwise from +x+y seen from above.
_CORNERS = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)


def _seed_frame_anchors() -> np.ndarray:
    half = FRAME_SIZE[:2] / 2 - BEAM_WIDTH / 2
    top = np.c_[_CORNERS * half, np.full(4, PULLEY_Z[0])]
    bottom = np.c_[_CORNERS * half, np.full(4, PULLEY_Z[1])]
    return np.vstack([top, bottom])


def _platform_corners(corners_xy: np.ndarray) -> np.ndarray:
    half = PLATFORM_SIZE / 2
    top = np.c_[corners_xy * half[:2], np.full(4, half[2])]
    bottom = np.c_[corners_xy * half[:2], np.full(4, -half[2])]
    return np.vstack([top, bottom])


def _seed_common() -> dict:
    half = FRAME_SIZE / 2
    names = [f"{level}_{c}" for level in ("top", "bottom") for c in ("pp", "mp", "mm", "pm")]
    return dict(
        pulley_radii=0.0,
        f_min=2.0,
        f_max=60.0,
        length_min=0.02,
        length_max=0.80,
        mass=0.25,
        p_PoPcm_P=(0.0, 0.0, 0.0),
        frame_box=[[-half[0], -half[1], 0.0], [half[0], half[1], FRAME_SIZE[2]]],
        platform_box=[-PLATFORM_SIZE / 2, PLATFORM_SIZE / 2],
        home_pose=[0.0, 0.0, 0.150, 0.0, 0.0, 0.0],
        cable_names=names,
        cable_EA=20e3,
        cable_damping=5.0,
        spool_radius=0.010,
        rotor_inertia=2.0e-5,
        spool_viscous_friction=2e-4,
        spool_coulomb_friction=5e-3,
        torque_max=0.40,
    )


def seed() -> dict:
    """The paper's 8-cable robot, each cable to the nearest platform corner."""
    return dict(
        frame_anchors=_seed_frame_anchors(), platform_anchors=_platform_corners(_CORNERS), name="seed", **_seed_common()
    )


def seed_crossed() -> dict:
    """The seed frame with each cable crossed to the neighbouring platform corner.

    Top cables go to the corner across in x, bottom cables to the corner across
    in y; the crossing opposes rotation about z that the straight layout
    barely resists (docs/robots.md compares the two).
    """
    top = _CORNERS * [-1, 1]
    bottom = _CORNERS * [1, -1]
    S = np.vstack([_platform_corners(top)[:4], _platform_corners(bottom)[4:]])
    return dict(frame_anchors=_seed_frame_anchors(), platform_anchors=S, name="seed_crossed", **_seed_common())


def caspr_reference_dir() -> str:
    """Where the full set of CASPR reference models lives (for tests and benchmarks, not shipped).

    $CDPR_CASPR_DIR, else ``../shared/reference/caspr`` beside the checkout.
    """
    env = os.environ.get("CDPR_CASPR_DIR")
    if env:
        return env
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, "..", "..", "..", "shared", "reference", "caspr"))


SHIPPED_CASPR_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "caspr")
"""CASPR's model files the package ships (BSD 3-Clause, the licence notice beside them)."""


def ipanema2() -> dict:
    """IPAnema 2 (Fraunhofer IPA) read from CASPR's model files, shipped in ``cdpr_drake/data/caspr``."""
    folder = os.path.join(SHIPPED_CASPR_DIR, "IPAnema_2")
    fields = fields_from_caspr(
        os.path.join(folder, "IPAnema_2_bodies.xml"), os.path.join(folder, "IPAnema_2_cables.xml")
    )
    return {**fields, "name": "ipanema2"}


def cogiro() -> dict:
    """CoGiRo (LIRMM / Tecnalia, about 15 x 11 x 5.5 m, suspended) read from CASPR's model files, shipped in
    ``cdpr_drake/data/caspr``."""
    folder = os.path.join(SHIPPED_CASPR_DIR, "CoGiRo")
    fields = fields_from_caspr(os.path.join(folder, "CoGiRo_bodies.xml"), os.path.join(folder, "CoGiRo_cables.xml"))
    return {**fields, "name": "cogiro"}


# The building-scale robot (docs/robots.md gives each number's source).
BUILDING_PYLONS = (8.0, 6.8, 6.0)  # pylon tops at (+-x, +-y), cable exits at height z (m)
BUILDING_EXIT_OFFSET = 0.3  # the two cable exits on a pylon top, 0.3 m apart along x and y (m)
BUILDING_PLATFORM_SIZE = (1.1, 1.0, 1.5)  # x, y, z (m); P at the centre of its bottom face
STEEL_ROPE_6MM = dict(cable_EA=1.5e6, cable_weight=1.28)  # 6x19 class wire rope: N, N/m


def building() -> dict:
    """A suspended 8-cable robot for a single-storey house foundation of about 10 x 8 m.

    CoGiRo's layout (four pylons, two cables from each top, crossed to the top
    and bottom of the platform) made symmetric and sized so that the platform
    holds a brick over the whole of a 10 x 8 m house at floor level with at
    least 100 N of capacity margin: pylon tops at (+-8.0, +-6.8, 6.0) m, a
    1.1 x 1.0 x 1.5 m platform of 120 kg (a CoGiRo-size platform, made taller,
    with a brick gripper and a mortar pump), 6 mm steel
    wire rope (EA 1.5 MN, 1.28 N/m: it sags), 3 kN winches (100 N minimum
    tension as CoGiRo's) on 60 mm drums, 2 m/s cable speed.
    """
    X, Y, Z = BUILDING_PYLONS
    a = BUILDING_EXIT_OFFSET
    # Per pylon (counter-clockwise from -x-y) the exit nearer the x side goes to a bottom corner across
    # in x, the other to a top corner across in y (CoGiRo's crossing).
    U, S = [], []
    sx, sy, sz = BUILDING_PLATFORM_SIZE[0] / 2, BUILDING_PLATFORM_SIZE[1] / 2, BUILDING_PLATFORM_SIZE[2]
    for cx, cy in ((-1, -1), (-1, 1), (1, 1), (1, -1)):
        U.append([cx * (X - a), cy * Y, Z])
        S.append([-cx * sx, cy * (sy - 0.01), 0.0])
        U.append([cx * X, cy * (Y - a), Z])
        S.append([cx * sx, -cy * (sy - 0.15), sz])
    return dict(
        frame_anchors=np.array(U),
        platform_anchors=np.array(S),
        name="building",
        pulley_radii=0.0,
        f_min=100.0,
        f_max=3000.0,
        length_min=0.5,
        length_max=25.0,
        mass=120.0,
        p_PoPcm_P=(0.0, 0.0, 0.3),
        frame_box=[[-X, -Y, 0.0], [X, Y, Z]],
        platform_box=[[-sx, -sy, 0.0], [sx, sy, sz]],
        home_pose=[0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        cable_names=[f"{c}_{level}" for c in ("mm", "mp", "pp", "pm") for level in ("low", "high")],
        cable_damping=3000.0,
        spool_radius=0.060,
        rotor_inertia=0.15,
        spool_viscous_friction=0.5,
        spool_coulomb_friction=2.0,
        torque_max=220.0,
        **STEEL_ROPE_6MM,
    )


PRESETS: dict[str, Callable[[], dict]] = {
    "seed": seed,
    "seed_crossed": seed_crossed,
    "ipanema2": ipanema2,
    "cogiro": cogiro,
    "building": building,
}
