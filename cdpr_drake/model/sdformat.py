"""Export a robot as SDFormat, for other Drake users to load with ``Parser``.

The model holds the frame (welded to the world, visual only), the platform
(free link with the robot's mass and inertia) and one spool per cable on a
revolute joint (rotor inertia, viscous damping). Cables are not rigid-body
elements and are left out: pair the model with
:class:`cdpr_drake.systems.Winches` and the kernels of :mod:`cdpr_drake.cables.winch_law` (see docs/robots.md).
"""

from __future__ import annotations

from xml.sax.saxutils import escape

import numpy as np

from cdpr_drake.model.robot import CableRobot

SPOOL_MASS = 0.05  # kg, as in cdpr_drake.diagrams.plant
_QUOTE = {'"': "&quot;"}


def _numbers(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _pose(xyz, rpy=(0.0, 0.0, 0.0)) -> str:
    """An SDFormat <pose>: x y z roll pitch yaw."""
    return _numbers((*xyz, *rpy))


def _box_visual(name: str, xyz, size, rgba) -> str:
    return (
        f'<visual name="{name}"><pose>{_pose(xyz)}</pose><geometry><box><size>{_numbers(size)}</size></box>'
        f"</geometry><material><diffuse>{' '.join(map(str, rgba))}</diffuse></material></visual>"
    )


def robot_to_sdformat(robot: CableRobot, model_name: str | None = None) -> str:
    """The SDFormat 1.9 text of ``robot``'s frame, platform and spools."""
    name = escape(model_name or f"cdpr_{robot.name}", _QUOTE)
    lo, hi = robot.frame_box
    size = hi - lo
    beam = min(float(size.min()) / 15, 0.1)
    centre = (lo + hi) / 2
    frame_visuals = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for j, (u, v) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
            c = centre.copy()
            c[others[0]] = (lo, hi)[u][others[0]] + (beam / 2 if u == 0 else -beam / 2)
            c[others[1]] = (lo, hi)[v][others[1]] + (beam / 2 if v == 0 else -beam / 2)
            dims = np.full(3, beam)
            dims[axis] = size[axis]
            frame_visuals.append(_box_visual(f"beam_{axis}_{j}", c, dims, (0.65, 0.67, 0.7, 1)))
    I = robot.I_PPcm_P
    plo, phi = robot.platform_box
    parts = [
        '<?xml version="1.0"?>',
        f'<sdf version="1.9"><model name="{name}">',
        f'<link name="ground">{"".join(frame_visuals)}</link>',
        '<joint name="ground_weld" type="fixed"><parent>world</parent><child>ground</child></joint>',
        '<link name="platform">',
        f"<inertial><pose>{_pose(robot.p_PoPcm_P)}</pose><mass>{robot.mass:.9g}</mass><inertia>"
        f"<ixx>{I[0, 0]:.9g}</ixx><ixy>{I[0, 1]:.9g}</ixy><ixz>{I[0, 2]:.9g}</ixz>"
        f"<iyy>{I[1, 1]:.9g}</iyy><iyz>{I[1, 2]:.9g}</iyz><izz>{I[2, 2]:.9g}</izz></inertia></inertial>",
        _box_visual("box", (plo + phi) / 2, phi - plo, (0.95, 0.55, 0.15, 1)),
        "</link>",
    ]
    for i, cable_name in enumerate(robot.cable_names):
        cable = escape(cable_name, _QUOTE)  # names are free text (CASPR's have spaces and brackets)
        J = float(robot.rotor_inertia[i])
        rho = float(robot.spool_radius[i])
        parts += [
            f'<link name="spool_{cable}"><pose>{_pose(robot.frame_anchors[i])}</pose>',
            f"<inertial><mass>{SPOOL_MASS}</mass><inertia><ixx>{J}</ixx><iyy>{J}</iyy><izz>{J}</izz>"
            "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>",
            f'<visual name="drum"><geometry><cylinder><radius>{rho:.9g}</radius><length>{1.5 * beam:.9g}</length>'
            "</cylinder></geometry></visual></link>",
            f'<joint name="spool_joint_{cable}" type="revolute"><parent>ground</parent><child>spool_{cable}</child>'
            f"<axis><xyz>0 0 1</xyz><dynamics><damping>{float(robot.spool_viscous_friction[i]):.9g}</damping>"
            f"</dynamics><limit><effort>{float(robot.torque_max[i]):.9g}</effort></limit></axis></joint>",
        ]
    parts.append("</model></sdf>")
    return "\n".join(parts)
