"""Reading and writing robots: cdpr-drake YAML and CASPR's XML models.

YAML schema (SI units, angles in degrees at this edge only)::

    name: seed
    frame_anchors: [[x, y, z], ...]        # U_i in W (m), n >= 6 rows
    platform_anchors: [[x, y, z], ...]     # S_i in P (m)
    home_pose: {xyz: [x, y, z], rpy_deg: [roll, pitch, yaw]}
    f_min: 2.0                             # N, a number or n numbers
    cable_weight: 1.28                     # N per unstretched metre (0: massless cables, the default)
    ...                                    # any other CableRobot field

Every error is a :class:`RobotFileError` whose message starts with the file
name, names the field and says what is wrong, on one line.
"""

from __future__ import annotations

import dataclasses
import os
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np
import yaml
from pydrake.math import RollPitchYaw, RotationMatrix

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import RobotFileError
from cdpr_drake.common.files import write_text_atomic

REQUIRED = ("frame_anchors", "platform_anchors")


def fields_from_yaml(path: str, known: set[str]) -> dict:
    """A robot YAML file's fields (the strict safe loader of :mod:`cdpr_drake.common.input_checks`)."""
    return fields_from_dict(input_checks.load_yaml(path, RobotFileError, input_checks.SMALL_FILE), known, source=path)


def fields_from_dict(data: Any, known: set[str], source: str = "robot") -> dict:
    """The CableRobot fields of the YAML schema's mapping; ``known``: the field names; errors name ``source``."""
    input_checks.mapping(data, source, RobotFileError, known - {"extra", "derived_fields"}, REQUIRED)
    kwargs = dict(data)
    if "home_pose" in kwargs:
        kwargs["home_pose"] = _home_pose_from_yaml(kwargs["home_pose"], source)
    return kwargs


def _home_pose_from_yaml(value: Any, source: str) -> np.ndarray:
    where = f"{source}: field 'home_pose'"
    if not isinstance(value, dict):  # the natural guess, [x, y, z, roll, pitch, yaw], leaves the angle unit open
        raise RobotFileError(
            f"{where}: expected {{xyz: [x, y, z], rpy_deg: [roll, pitch, yaw]}} (m and degrees), "
            f"got {input_checks.short(value)}"
        )
    input_checks.mapping(value, where, RobotFileError, {"xyz", "rpy_deg"})
    limit = input_checks.MAX_COORDINATE
    xyz = input_checks.array(value.get("xyz", [0, 0, 0]), f"{where} xyz", RobotFileError, (3,), -limit, limit, "m")
    rpy = input_checks.array(
        value.get("rpy_deg", [0, 0, 0]), f"{where} rpy_deg", RobotFileError, (3,), -360, 360, "deg"
    )
    return np.r_[xyz, np.deg2rad(rpy)]


def robot_to_dict(robot: Any) -> dict:
    """The YAML schema's mapping of a CableRobot (plain lists and floats)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(robot):
        if f.name in ("extra", "derived_fields"):
            continue
        value = getattr(robot, f.name)
        if f.name == "home_pose":
            value = {"xyz": value[:3].tolist(), "rpy_deg": np.rad2deg(value[3:]).tolist()}
        elif isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def robot_to_yaml(robot: Any, path: str | None = None) -> str:
    """A CableRobot as YAML text; written atomically to ``path`` if given."""
    text = yaml.safe_dump(robot_to_dict(robot), sort_keys=False, default_flow_style=None)
    if path is not None:
        write_text_atomic(path, text)
    return text


# ------------------------------------------------------------------- CASPR XML
def _vector(element: ET.Element | None, tag: str, source: str, size: int = 3) -> np.ndarray:
    node = element.find(tag) if element is not None else None
    if node is None or node.text is None:
        raise RobotFileError(f"{source}: element '{tag}': missing")
    v = _floats(node.text, f"{source}: element '{tag}'")
    if v.shape != (size,):
        raise RobotFileError(f"{source}: element '{tag}': expected {size} numbers, got {v.size}")
    return v


def _floats(text: str, where: str) -> np.ndarray:
    """The finite numbers of an XML text, or a one-line error quoting it shortened."""
    values = [input_checks.parse_number(s) for s in text.split()]
    if any(v is None for v in values):
        raise RobotFileError(f"{where}: expected finite numbers in ASCII digits, got {input_checks.short(text)}")
    return np.array(values, dtype=float)


def _child(element: ET.Element | None, tag: str, source: str) -> ET.Element:
    node = element.find(tag) if element is not None else None
    if node is None:
        raise RobotFileError(f"{source}: element '{tag}': missing")
    return node


def _number(element: ET.Element | None, tag: str, source: str) -> float:
    return float(_vector(element, tag, source, size=1)[0])


def _parse(path: str) -> ET.Element:
    data = input_checks.read_bytes(path, RobotFileError)
    try:
        return ET.fromstring(data)
    except ET.ParseError as e:
        raise RobotFileError(f"{path}: not valid XML ({input_checks.short(str(e), 80)})") from None
    except (LookupError, ValueError, UnicodeError) as e:  # an unknown or wrong encoding declaration
        raise RobotFileError(f"{path}: cannot be decoded ({input_checks.short(str(e), 80)})") from None


def _caspr_R(angles: np.ndarray) -> np.ndarray:
    """CASPR's SPATIAL_EULER_XYZ rotation, R = Rx(a) Ry(b) Rz(c)."""
    Rx = RotationMatrix.MakeXRotation(angles[0])
    Ry = RotationMatrix.MakeYRotation(angles[1])
    Rz = RotationMatrix.MakeZRotation(angles[2])
    return (Rx @ Ry @ Rz).matrix()


def fields_from_caspr(bodies_xml: str, cables_xml: str, cable_set: str | None = None) -> dict:
    """Reads a single-link spatial robot from CASPR's bodies and cables XML files.

    Supported: one ``link_rigid`` with a ``SPATIAL_EULER_XYZ`` joint; ``cable_ideal``
    cables with ``attachment_reference`` "joint" or "com"; frame attachments on
    link 0 or ``base_rotating_pulley`` (fixed location, radius, entry vector).
    The joint frame becomes P; CASPR's q_initial (XYZ Euler angles) becomes
    the home pose in Drake's roll-pitch-yaw.
    """
    bodies = _parse(bodies_xml)
    links = bodies.findall("./links/link_rigid")
    if len(links) != 1:
        raise RobotFileError(f"{bodies_xml}: expected one link_rigid (a single-link robot), found {len(links)}")
    link = links[0]
    joint = _child(link, "joint", bodies_xml)
    jtype = joint.get("type")
    if jtype != "SPATIAL_EULER_XYZ":
        raise RobotFileError(
            f"{bodies_xml}: joint type {input_checks.short(jtype)} is not supported (SPATIAL_EULER_XYZ only)"
        )
    physical = link.find("physical")
    mass = _number(physical, "mass", bodies_xml)
    p_com = _vector(physical, "com_location", bodies_xml)
    inertia_node = _child(physical, "inertia", bodies_xml)
    I = np.array(
        [
            [
                _number(inertia_node, "Ixx", bodies_xml),
                _number(inertia_node, "Ixy", bodies_xml),
                _number(inertia_node, "Ixz", bodies_xml),
            ],
            [0.0, _number(inertia_node, "Iyy", bodies_xml), _number(inertia_node, "Iyz", bodies_xml)],
            [0.0, 0.0, _number(inertia_node, "Izz", bodies_xml)],
        ]
    )
    I = np.triu(I) + np.triu(I, 1).T
    ref = inertia_node.get("ref", "com")
    if ref not in ("com", "joint"):
        raise RobotFileError(f"{bodies_xml}: inertia ref {input_checks.short(ref)} is not supported (com or joint)")
    if ref == "joint":  # parallel-axis shift to the centre of mass
        I = I - mass * (p_com @ p_com * np.eye(3) - np.outer(p_com, p_com))
    q0 = joint.get("q_initial")
    home = np.zeros(6)
    if q0:
        q = _floats(q0, f"{bodies_xml}: attribute 'q_initial'")
        if q.shape != (6,):
            raise RobotFileError(f"{bodies_xml}: attribute 'q_initial': expected 6 numbers")
        home = np.r_[q[:3], RollPitchYaw(RotationMatrix(_caspr_R(q[3:]))).vector()]

    root = _parse(cables_xml)
    set_id = cable_set or root.get("default_cable_set")
    sets = {str(s.get("id")): s for s in root.findall("cable_set")}
    if set_id is None or set_id not in sets:
        raise RobotFileError(
            f"{cables_xml}: cable set {input_checks.short(set_id)} not found; "
            f"the file has {input_checks.short(sorted(sets))}"
        )
    U: list[np.ndarray] = []
    S: list[np.ndarray] = []
    radii: list[float] = []
    axes: list[np.ndarray] = []
    fmin: list[float] = []
    fmax: list[float] = []
    names: list[str] = []
    for cable in sets[set_id]:
        if not isinstance(cable.tag, str):
            continue
        name = cable.get("name", str(len(names)))
        where = f"{cables_xml}: cable {input_checks.short(name)}"
        if cable.tag != "cable_ideal":
            raise RobotFileError(
                f"{where}: cable type {input_checks.short(cable.tag)} is not supported (cable_ideal only)"
            )
        reference = cable.get("attachment_reference", "joint")
        if reference not in ("joint", "com"):
            raise RobotFileError(f"{where}: attachment_reference {input_checks.short(reference)} is not supported")
        props = _child(cable, "properties", where)
        fmin.append(_number(props, "force_min", where))
        fmax.append(_number(props, "force_max", where))
        u = s = None
        radius, axis = 0.0, np.array([0.0, 0.0, 1.0])
        for att in _child(cable, "attachments", where):
            if att.tag == "base_rotating_pulley":
                u = _vector(att, "fixed_location", where)
                radius = _number(att, "pulley_radius", where)
                axis = _vector(att, "cable_entry_vector", where)
            elif att.tag == "attachment":
                link_num = (att.findtext("link") or "").strip()
                loc = _vector(att, "location", where)
                if link_num == "0":
                    u = loc
                elif link_num == "1":
                    s = loc + p_com if reference == "com" else loc
                else:
                    raise RobotFileError(
                        f"{where}: attachment to link {input_checks.short(link_num)}: single-link robots only"
                    )
        if u is None or s is None:
            raise RobotFileError(f"{where}: needs one frame and one platform attachment")
        U.append(u)
        S.append(s)
        radii.append(radius)
        axes.append(axis)
        names.append(name)
    # CASPR does not require unique names (MACARM repeats "1"): number repeats.
    names = [nm if names.index(nm) == i else f"{nm} ({i})" for i, nm in enumerate(names)]
    return dict(
        frame_anchors=np.array(U),
        platform_anchors=np.array(S),
        pulley_radii=radii,
        pulley_axes=np.array(axes),
        f_min=fmin,
        f_max=fmax,
        mass=mass,
        p_PoPcm_P=p_com,
        I_PPcm_P=I,
        home_pose=home,
        frame_box=_caspr_frame_box(np.array(U), home),
        cable_names=names,
        name=link.get("name", os.path.basename(bodies_xml)),
    )


def _caspr_frame_box(U: np.ndarray, home: np.ndarray) -> np.ndarray | None:
    """The frame box of a CASPR model: the anchors' box, down to the floor for a suspended robot.

    CASPR's base frame stands on the floor (z = 0); a robot whose frame anchors
    all lie above its home pose hangs its platform anywhere down to there.
    Other robots keep the default box (:class:`CableRobot`).
    """
    if U.ndim != 2 or U.shape[1] != 3 or not np.all(U[:, 2] > home[2]):
        return None
    lo, hi = U.min(axis=0), U.max(axis=0)
    lo[2] = min(0.0, home[2])
    return np.array([lo, hi])
