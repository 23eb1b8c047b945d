"""Design comparison of the straight (seed) and crossed (seed_crossed) cable layouts.

Run: .venv/bin/python benchmarks/compare_designs.py
Prints: workspace volumes (with and without interference), Jacobian conditioning
at home, rotational stiffness at home, and the largest yaw each can hold at home.
"""

from __future__ import annotations

import numpy as np

from cdpr_drake import CableRobot, jacobian
from cdpr_drake.statics import stiffness_matrix
from cdpr_drake.statics.workspace import capacity_margin, compute_workspace


def max_holdable_angle(robot: CableRobot, axis: int) -> float:
    """Largest rotation about ``axis`` (deg) at the home position that the cables hold against gravity."""
    lo, hi = 0.0, 45.0
    for _ in range(30):
        mid = (lo + hi) / 2
        pose = robot.home_pose.copy()
        pose[3 + axis] = np.deg2rad(mid)
        lo, hi = (mid, hi) if capacity_margin(robot, pose[None])[0][0] >= 0 else (lo, mid)
    return lo


def main() -> None:
    print(f"{'':<34}{'seed':>14}{'seed_crossed':>14}")
    rows: dict[str, list[str]] = {}
    for name in ("seed", "seed_crossed"):
        robot = CableRobot.preset(name)
        full = compute_workspace(robot, 50)
        wf = compute_workspace(robot, 50, criteria=("wrench_feasible", "inside_frame"))
        s = np.linalg.svd(jacobian(robot, robot.home_pose), compute_uv=False)
        K = stiffness_matrix(robot, robot.home_pose)
        k_rot = np.linalg.eigvalsh(K[3:, 3:])
        k_tr = np.linalg.eigvalsh(K[:3, :3])
        values = {
            "workspace, all criteria (litres)": f"{full.volume * 1e3:.2f}",
            "wrench-feasible only (litres)": f"{wf.volume * 1e3:.2f}",
            "cond(J) at home": f"{s[0] / s[-1]:.0f}",
            "smallest singular value of J": f"{s[-1]:.4f}",
            "rot. stiffness min (N m/rad)": f"{k_rot[0]:.1f}",
            "rot. stiffness max (N m/rad)": f"{k_rot[-1]:.1f}",
            "transl. stiffness min (kN/m)": f"{k_tr[0] / 1e3:.1f}",
            "max roll held at home (deg)": f"{max_holdable_angle(robot, 0):.1f}",
            "max pitch held at home (deg)": f"{max_holdable_angle(robot, 1):.1f}",
            "max yaw held at home (deg)": f"{max_holdable_angle(robot, 2):.1f}",
        }
        for key, v in values.items():
            rows.setdefault(key, []).append(v)
    for key, (a, b) in rows.items():
        print(f"{key:<34}{a:>14}{b:>14}")


if __name__ == "__main__":
    main()
