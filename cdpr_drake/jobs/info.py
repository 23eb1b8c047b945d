"""The info job (``cdpr-drake info``): a robot on one screen."""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay, QhullError

from cdpr_drake.kinematics.conditioning import conditioning
from cdpr_drake.kinematics.loop_closure import inverse_kinematics, jacobian
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics.orientation import orientation_capability


def robot_summary(robot: CableRobot) -> str:
    """A one-screen text summary: anchors, limits and the Jacobian at home."""
    home = robot.home_pose
    lengths = inverse_kinematics(robot, home)
    J = jacobian(robot, home)
    sv = np.linalg.svd(J, compute_uv=False)
    redundancy = (
        f"redundancy {robot.redundancy}" if robot.redundancy else "not redundant (n = 6: tensions cannot be adjusted)"
    )
    lines = [
        f"robot '{robot.name}': {robot.n_cables} cables, {redundancy}",
        f"platform mass {robot.mass:g} kg; home pose xyz {np.round(home[:3], 4).tolist()} m, "
        f"rpy {np.round(np.rad2deg(home[3:]), 3).tolist()} deg",
        "",
        f"{'cable':<12}{'U_i in W (m)':>30}{'S_i in P (m)':>30}{'l_i home':>10}"
        f"{'f_min':>8}{'f_max':>8}{'pulley r':>10}",
    ]
    for i in range(robot.n_cables):
        U = " ".join(f"{v:9.4f}" for v in robot.frame_anchors[i])
        S = " ".join(f"{v:9.4f}" for v in robot.platform_anchors[i])
        lines.append(
            f"{robot.cable_names[i]:<12}{U:>30}{S:>30}{lengths[i]:10.4f}"
            f"{robot.f_min[i]:8.2f}{robot.f_max[i]:8.2f}{robot.pulley_radii[i]:10.4f}"
        )
    lines += [
        "",
        f"cable length limits {robot.length_min.min():g} .. {robot.length_max.max():g} m",
        "Jacobian J at home (l_dot = J [v; w]):",
        "  singular values " + " ".join(f"{s:.4g}" for s in sv),
        f"  condition number {sv[0] / sv[-1]:.4g}" if sv[-1] > 0 else "  condition number inf",
        "  " + conditioning(robot, home).verdict(),
        *("  warning: " + text for text in home_warnings(robot)),
        orientation_capability(robot).describe(),
        "",
        winch_summary(robot),
    ]
    return "\n".join(lines)


def home_warnings(robot: CableRobot) -> list[str]:
    """What is wrong with the home pose's place among the frame anchors: at or above every one of them (no
    cable can hold the platform up there), or outside the anchors' footprint, the convex hull of their
    (x, y) (then no cable pulls the platform back towards the frame from that side)."""
    p = robot.home_pose[:3]
    U = robot.frame_anchors
    out = []
    if p[2] >= U[:, 2].max():
        out.append(
            f"home z {p[2]:g} m is at or above every frame anchor (the highest at {U[:, 2].max():g} m): no cable "
            "can hold the platform up there; put home below the upper anchors"
        )
    if not _inside_footprint(U[:, :2], p[:2]):
        out.append(
            f"home x, y {np.round(p[:2], 4).tolist()} m is outside the frame anchors' footprint (the convex hull of "
            "their x, y): no cable pulls the platform back from that side; put home within the frame"
        )
    return out


def _inside_footprint(points: np.ndarray, p: np.ndarray) -> bool:
    """True if ``p`` (2,) lies in the convex hull of ``points`` (n, 2) (or they span no area)."""
    try:
        return bool(Delaunay(points).find_simplex(p[None])[0] >= 0)
    except QhullError:  # anchors on a line: no area to be outside of
        return True


def winch_summary(robot: CableRobot) -> str:
    """The winches: their fields (and which were sized from the robot), and the tension each can deliver."""
    derived = set(robot.derived_fields)

    def field(name: str, unit: str) -> str:
        values = np.asarray(getattr(robot, name))
        text = f"{values.min():.4g}" if np.ptp(values) == 0 else f"{values.min():.4g} .. {values.max():.4g}"
        return f"{name} {text} {unit}" + (" (sized from f_max and mass)" if name in derived else "")

    lines = [
        "winches and cables:",
        "  " + field("spool_radius", "m") + "; " + field("torque_max", "N m"),
        "  " + field("rotor_inertia", "kg m^2") + "; " + field("cable_EA", "N"),
        "  "
        + field("cable_damping", "N s")
        + "; "
        + field("spool_viscous_friction", "N m s/rad")
        + "; "
        + field("spool_coulomb_friction", "N m"),
    ]
    deliverable = robot.torque_max / robot.spool_radius
    short = np.flatnonzero(deliverable < robot.f_max)
    if short.size:
        names = ", ".join(robot.cable_names[i] for i in short[:4]) + (" ..." if short.size > 4 else "")
        lines.append(
            f"  warning: the winches of {short.size} cables ({names}) can pull at most "
            f"{deliverable[short].min():.4g} N (torque_max / spool_radius), below their f_max "
            f"{robot.f_max[short].max():.4g} N: plans are checked against the torque, so tensions above "
            f"{deliverable[short].min():.4g} N are refused"
        )
    return "\n".join(lines)
