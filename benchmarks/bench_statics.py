"""Statics benchmark: tension distribution per pose, and a 50^3 wrench-feasible grid.

Run: .venv/bin/python benchmarks/bench_statics.py
"""

from __future__ import annotations

import time

import numpy as np

from cdpr_drake import CableRobot
from cdpr_drake.statics import METHODS, tension_distribution
from cdpr_drake.statics.workspace import compute_workspace, sample_poses


def per_pose_us(robot: CableRobot, poses: np.ndarray, method: str, repeats: int) -> tuple[float, float, float]:
    """Median us per pose for one batched call and for one call per pose, and the feasible fraction."""
    batched, single = [], []
    feasible = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = tension_distribution(robot, poses, method=method, compute_violation=False)
        batched.append((time.perf_counter() - t0) / poses.shape[0])
        feasible = float(np.mean(res.feasible))
        few = poses[:100]
        t0 = time.perf_counter()
        for x in few:
            tension_distribution(robot, x, method=method, compute_violation=False)
        single.append((time.perf_counter() - t0) / few.shape[0])
    return float(np.median(batched) * 1e6), float(np.median(single) * 1e6), feasible


def main() -> None:
    rng = np.random.default_rng(0)
    robot = CableRobot.preset("seed")
    poses = sample_poses(robot, 2000, rng, max_angle=np.deg2rad(2))
    print(
        f"{'method':<22}{'batched us/pose':>16}{'single call us':>16}{'feasible':>10}"
        "   (seed robot, workspace poses, |angles| <= 2 deg; median of 3)"
    )
    for method in METHODS:
        sub = poses if method in ("closed_form", "improved_closed_form") else poses[:300]
        batched, single, feasible = per_pose_us(robot, sub, method, 3)
        print(f"{method:<22}{batched:16.1f}{single:16.1f}{100 * feasible:9.1f}%")
    compute_workspace(robot, 8)  # compile
    times, volume = [], 0.0
    for _ in range(3):
        result = compute_workspace(robot, 50)
        times.append(result.seconds)
        volume = result.volume
    print(
        f"\n50 x 50 x 50 wrench-feasible grid, seed robot: {np.median(times):.2f} s (median of 3), "
        f"volume {volume * 1e3:.2f} litres"
    )
    print("CASPR's published figure for its IPAnema 2 wrench-closure workspace: 89-455 s (MATLAB, other hardware)")
    ip = None
    try:
        ip = CableRobot.preset("ipanema2")
    except Exception as e:
        print(f"ipanema2 skipped: {e}")
    if ip is not None:
        result = compute_workspace(ip, 50, criteria=("wrench_closure",))
        print(f"50 x 50 x 50 wrench-closure grid, IPAnema 2: {result.seconds:.2f} s, volume {result.volume:.2f} m^3")


if __name__ == "__main__":
    main()
