"""The info job (``cdpr-drake info``): a robot on one screen."""

from __future__ import annotations

import numpy as np

from cdpr_drake.kinematics import inverse_kinematics, jacobian
from cdpr_drake.robot import CableRobot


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
        f"  condition number {sv[0] / sv[-1]:.4g}",
    ]
    return "\n".join(lines)
