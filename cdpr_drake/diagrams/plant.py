"""The MultibodyPlant of a cable robot: ground (frame and pulleys), platform, winch spools.

Model instances (the paper's Simscape blocks in brackets):
  * ``ground`` [Ground]: the frame's edges and the pulleys, visual geometry welded to the world;
  * ``platform``: the end effector, a free body with the robot's mass and inertia;
  * ``winches`` [Joint Connections]: one spool per cable on a revolute joint with a
    JointActuator, the rotor inertia and viscous friction; the cable forces come
    from :class:`cdpr_drake.systems.CableForceSystem`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    QuaternionFloatingJoint,
    RevoluteJoint,
    RigidBody,
    RotationalInertia,
    SpatialInertia,
    UnitInertia,
)

from cdpr_drake.robot import CableRobot

FRAME_RGBA = np.array((0.65, 0.67, 0.7, 1.0))
PULLEY_RGBA = np.array((0.15, 0.15, 0.15, 1.0))
PLATFORM_RGBA = np.array((0.95, 0.55, 0.15, 1.0))
SPOOL_RGBA = np.array((0.2, 0.35, 0.7, 1.0))
SPOOL_MASS = 0.05  # kg, the spool body's mass (its inertia about the axis is the robot's rotor inertia)


@dataclass
class CdprPlant:
    """Handles to the plant's parts."""

    plant: MultibodyPlant
    scene_graph: object
    platform: RigidBody
    spool_joints: list[RevoluteJoint]


def _frame_edges(box: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The 12 edges of an axis-aligned box as (centre, size) pairs, size 0 along the thickness."""
    lo, hi = box
    c, s = (lo + hi) / 2, hi - lo
    edges = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for u in (lo[others[0]], hi[others[0]]):
            for v in (lo[others[1]], hi[others[1]]):
                centre = c.copy()
                centre[others[0]], centre[others[1]] = u, v
                size = np.zeros(3)
                size[axis] = s[axis]
                edges.append((centre, size))
    return edges


def add_cdpr_plant(builder, robot: CableRobot) -> CdprPlant:
    """Adds the continuous MultibodyPlant and SceneGraph of ``robot`` to ``builder`` (finalized)."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    ground = plant.AddModelInstance("ground")
    platform_instance = plant.AddModelInstance("platform")
    winches = plant.AddModelInstance("winches")
    del ground  # the frame's geometry is on the world body

    # Ground: frame edges (beams) and pulleys.
    world = plant.world_body()
    size = robot.frame_box[1] - robot.frame_box[0]
    beam = min(float(size.min()) / 15, 0.1)  # the seed's 20 mm extrusions
    inner = robot.frame_box + np.array([[1.0], [-1.0]]) * beam / 2
    for j, (centre, extent) in enumerate(_frame_edges(inner)):
        dims = np.where(extent > 0, extent, beam)
        plant.RegisterVisualGeometry(world, RigidTransform(centre), Box(*dims), f"ground/beam_{j}", FRAME_RGBA)
    pulley_r = max(float(np.max(robot.pulley_radii)), 0.6 * beam / 2)
    for i, name in enumerate(robot.cable_names):
        plant.RegisterVisualGeometry(
            world, RigidTransform(robot.frame_anchors[i]), Sphere(pulley_r), f"ground/pulley_{name}", PULLEY_RGBA
        )

    # The platform: a free body, P at the platform origin Po.
    inertia = SpatialInertia.MakeFromCentralInertia(
        robot.mass,
        robot.p_PoPcm_P,
        RotationalInertia(*np.diag(robot.I_PPcm_P), robot.I_PPcm_P[0, 1], robot.I_PPcm_P[0, 2], robot.I_PPcm_P[1, 2]),
    )
    platform = plant.AddRigidBody("platform", platform_instance, inertia)
    # Added before the spools' joints so the platform's DoFs come first in the state.
    free = plant.AddJoint(QuaternionFloatingJoint("platform_free", plant.world_frame(), platform.body_frame()))
    lo, hi = robot.platform_box
    plant.RegisterVisualGeometry(
        platform, RigidTransform((lo + hi) / 2), Box(*(hi - lo)), "platform/box", PLATFORM_RGBA
    )

    # Winches: a spool per cable beside its pulley, outwards from the frame centre.
    centre = robot.frame_box.mean(axis=0)
    joints = []
    for i, name in enumerate(robot.cable_names):
        J = float(robot.rotor_inertia[i])
        unit = UnitInertia.AxiallySymmetric(J / SPOOL_MASS, J / SPOOL_MASS, [0.0, 0.0, 1.0])
        spool = plant.AddRigidBody(f"spool_{name}", winches, SpatialInertia(SPOOL_MASS, np.zeros(3), unit))
        out = robot.frame_anchors[i] - centre
        out[2] = 0.0
        out = out / max(np.linalg.norm(out), 1e-12)
        X_WS = RigidTransform(
            RotationMatrix.MakeZRotation(np.arctan2(out[1], out[0])) @ RotationMatrix.MakeYRotation(np.pi / 2),
            robot.frame_anchors[i] + out * 4 * beam,
        )
        mount = plant.AddFrame(FixedOffsetFrame(f"spool_mount_{name}", plant.world_frame(), X_WS, winches))
        joint = plant.AddJoint(
            RevoluteJoint(
                f"spool_joint_{name}",
                mount,
                spool.body_frame(),
                [0.0, 0.0, 1.0],
                float(robot.spool_viscous_friction[i]),
            )
        )
        plant.AddJointActuator(f"motor_{name}", joint)
        rho = float(robot.spool_radius[i])
        plant.RegisterVisualGeometry(
            spool, RigidTransform(), Cylinder(rho, 1.5 * beam), f"winches/drum_{name}", SPOOL_RGBA
        )
        plant.RegisterVisualGeometry(
            spool,
            RigidTransform([rho, 0, 0]),
            Box(0.4 * rho, 0.4 * rho, 1.6 * beam),
            f"winches/mark_{name}",
            PULLEY_RGBA,
        )
        joints.append(joint)
    plant.Finalize()
    _check_state_layout(plant, free, joints)
    return CdprPlant(plant, scene_graph, platform, joints)


def _check_state_layout(plant: MultibodyPlant, free: QuaternionFloatingJoint, joints: list[RevoluteJoint]) -> None:
    """The cable-force kernel assumes q = [quat; p; theta], v = [w; v; theta_dot]."""
    n = len(joints)
    ok = (
        plant.num_positions() == 7 + n
        and plant.num_velocities() == 6 + n
        and free.position_start() == 0
        and free.velocity_start() == 0
        and [j.position_start() for j in joints] == list(range(7, 7 + n))
        and [j.velocity_start() for j in joints] == list(range(6, 6 + n))
    )
    if not ok:
        raise RuntimeError("unexpected MultibodyPlant state layout; the cable-force kernel needs updating")
