"""Which single-cable failures still leave a statically feasible pose at the point of failure.

Run: .venv/bin/python benchmarks/cable_failure_table.py
For each cable of the seed robot and a set of poses: the capacity margin (N)
of the remaining 7 cables against gravity; 'ok' where it is >= 0 (the
remaining cables can hold the platform there), '--' where they cannot.
"""

from __future__ import annotations

import numpy as np

from cdpr_drake import CableRobot
from cdpr_drake.statics.workspace import cable_failure_margins, capacity_margin

POSES = {
    "home (0, 0, 150)": [0.0, 0.0, 0.150],
    "low (0, 0, 80)": [0.0, 0.0, 0.080],
    "high (0, 0, 230)": [0.0, 0.0, 0.230],
    "+x +y (150, 100, 150)": [0.150, 0.100, 0.150],
    "-x (-200, 0, 120)": [-0.200, 0.0, 0.120],
}


def main() -> None:
    for name in ("seed", "seed_crossed"):
        robot = CableRobot.preset(name)
        poses = np.array([np.r_[p, 0.0, 0.0, 0.0] for p in POSES.values()])
        intact = capacity_margin(robot, poses)[0]
        margins = cable_failure_margins(robot, poses)
        print(f"\n{name}: capacity margin (N) after one cable breaks; intact robot first")
        print(f"{'cable':<14}" + "".join(f"{k:>24}" for k in POSES))
        print(f"{'(intact)':<14}" + "".join(f"{m:>20.3f} {'ok' if m >= 0 else '--':>3}" for m in intact))
        for i, cable in enumerate(robot.cable_names):
            print(f"{cable:<14}" + "".join(f"{m:>20.3f} {'ok' if m >= 0 else '--':>3}" for m in margins[i]))


if __name__ == "__main__":
    main()
