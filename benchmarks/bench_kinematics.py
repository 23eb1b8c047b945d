"""Kinematics benchmark: FK speed (cold, warm, scipy baseline), FK accuracy, batch IK.

Run: .venv/bin/python benchmarks/bench_kinematics.py [--accuracy-poses N]
Prints one table, all figures measured in this run on the same poses.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import least_squares

from cdpr_drake import CableRobot, forward_kinematics, inverse_kinematics
from cdpr_drake import _kernels as K
from cdpr_drake.pose import rotation_error
from cdpr_drake.workspace import sample_poses


def _median_us(fn, items) -> float:
    times = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def fk_speed(robot: CableRobot, poses: np.ndarray) -> dict:
    count = poses.shape[0]
    lengths = inverse_kinematics(robot, poses)
    forward_kinematics(robot, lengths[0])  # compile / warm caches
    cold = _median_us(lambda l: forward_kinematics(robot, l), lengths)
    # Warm: each solve starts from the previous pose of a smooth path (1 mm, 0.1 deg steps).
    t = np.linspace(0, 1, count)[:, None]
    step = np.r_[np.full(3, 1e-3), np.full(3, np.deg2rad(0.1))] * (count - 1)
    path = robot.home_pose + (t - 0.5) * step * 0.2
    path_lengths = inverse_kinematics(robot, path)
    pairs = list(zip(path_lengths[1:], path[:-1], strict=True))
    warm = _median_us(lambda lp: forward_kinematics(robot, lp[0], initial_guess=lp[1]), pairs)

    def scipy_solve(l):
        x0 = np.zeros(6)
        K.pott_box_centre(robot.frame_anchors, robot.platform_anchors, l, x0)
        return least_squares(lambda x: inverse_kinematics(robot, x) - l, x0, method="lm", xtol=1e-15, ftol=1e-15)

    baseline = _median_us(scipy_solve, lengths[: max(20, count // 10)])
    return dict(cold=cold, warm=warm, baseline=baseline)


def fk_accuracy(robot: CableRobot, poses: np.ndarray) -> dict:
    result = forward_kinematics(robot, inverse_kinematics(robot, poses))
    dp = np.linalg.norm(result.pose[:, :3] - poses[:, :3], axis=1)
    da = rotation_error(result.pose[:, 3:], poses[:, 3:])
    wrong = int(np.sum((dp > 1e-9) | (da > 1e-9) | ~result.converged))
    return dict(worst_p=float(dp.max()), worst_a=float(da.max()), wrong=wrong)


def ik_throughput(robot: CableRobot, count: int, rng: np.random.Generator, repeats: int = 5) -> float:
    # IK costs the same at every pose: uniform poses in the frame box, |angles| <= 15 deg.
    lo, hi = robot.frame_box
    poses = np.c_[rng.uniform(lo, hi, (count, 3)), rng.uniform(-1, 1, (count, 3)) * np.deg2rad(15)]
    inverse_kinematics(robot, poses[:50_000])
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        inverse_kinematics(robot, poses)
        times.append(time.perf_counter() - t0)
    return count / float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--accuracy-poses", type=int, default=10_000)
    parser.add_argument("--speed-poses", type=int, default=2_000)
    parser.add_argument("--ik-poses", type=int, default=1_000_000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    presets = ["seed", "seed_crossed", "ipanema2"]
    robots = {}
    for name in presets:
        try:
            robots[name] = CableRobot.preset(name)
        except Exception as e:  # ipanema2 needs ../shared
            print(f"skipping {name}: {e}")
    print(
        f"{'robot':<14}{'FK cold us':>11}{'FK warm us':>11}{'scipy lm us':>12}{'speed-up':>9}"
        f"{'worst dp m':>12}{'worst da rad':>13}{'wrong':>7}{'IK Mposes/s':>13}"
    )
    for name, robot in robots.items():
        poses = sample_poses(robot, args.accuracy_poses, rng, max_angle=np.deg2rad(15))
        s = fk_speed(robot, poses[: args.speed_poses])
        a = fk_accuracy(robot, poses)
        ik = ik_throughput(robot, args.ik_poses, rng) / 1e6
        print(
            f"{name:<14}{s['cold']:11.1f}{s['warm']:11.1f}{s['baseline']:12.0f}{s['baseline'] / s['cold']:8.0f}x"
            f"{a['worst_p']:12.1e}{a['worst_a']:13.1e}{a['wrong']:7d}{ik:13.1f}"
        )
    print(
        f"(FK accuracy over {args.accuracy_poses} random poses per robot, |roll|,|pitch|,|yaw| <= 15 deg; "
        f"FK times are medians over {args.speed_poses} solves; IK over {args.ik_poses} poses, median of 5)"
    )


if __name__ == "__main__":
    main()
