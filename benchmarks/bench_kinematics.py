"""Kinematics benchmark: FK correctness on every robot, FK speed (cold, warm, tail, scipy baseline), batch IK.

Run: .venv/bin/python benchmarks/bench_kinematics.py [--accuracy-poses N] [--random-robots N]

Robots: the presets, every CASPR model in ../shared/reference/caspr (skipped
with the reason when absent), and random robots (cdpr_drake.model.random_robots:
6 to 12 cables, spatial and suspended, frames of 0.5 to 20 m, a quarter with
pulleys). Poses: random, where the robot holds its platform against gravity
(workspace.sample_poses), |roll|, |pitch|, |yaw| <= 20 deg.

A pose is wrong when, for n >= 7 cables, FK's pose is more than 1e-9 m or
1e-9 rad from the original, and for n = 6 (several assembly modes) when its
lengths are off by more than fk_tolerance. A flag is wrong when
``converged`` disagrees with whether the pose has the lengths.
"""

from __future__ import annotations

import argparse
import glob
import os
import time

import numpy as np
from scipy.optimize import least_squares

from cdpr_drake import CableRobot, forward_kinematics, inverse_kinematics
from cdpr_drake.kinematics import _kernels as K
from cdpr_drake.kinematics import fk_tolerance
from cdpr_drake.kinematics import loop_closure as LC
from cdpr_drake.kinematics.pose import rotation_error
from cdpr_drake.model.presets import caspr_reference_dir
from cdpr_drake.model.random_robots import random_robot
from cdpr_drake.statics.workspace import WorkspaceError, sample_poses

MAX_ANGLE = np.deg2rad(20)


def _times_us(fn, items) -> np.ndarray:
    times = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        times.append(time.perf_counter() - t0)
    return np.array(times) * 1e6


def _paired_us(fn_a, fn_b, items) -> tuple[np.ndarray, np.ndarray]:
    """Both functions timed on each item in turn, so that the machine's load falls on both alike."""
    a, b = [], []
    for item in items:
        t0 = time.perf_counter()
        fn_a(item)
        t1 = time.perf_counter()
        fn_b(item)
        t2 = time.perf_counter()
        a.append(t1 - t0)
        b.append(t2 - t1)
    return np.array(a) * 1e6, np.array(b) * 1e6


def robots(count: int, rng: np.random.Generator) -> dict[str, CableRobot]:
    out = {name: CableRobot.preset(name) for name in ("seed", "seed_crossed")}
    folder = caspr_reference_dir()
    models = sorted(glob.glob(os.path.join(folder, "*", "*_bodies.xml")))
    if not models:
        print(f"skipping the CASPR models and ipanema2: none found in {folder}")
    else:
        out["ipanema2"] = CableRobot.preset("ipanema2")
    for bodies in models:
        cables = bodies.replace("_bodies.xml", "_cables.xml")
        out["caspr:" + os.path.basename(os.path.dirname(bodies))] = CableRobot.from_caspr(bodies, cables)
    made = drawn = 0
    while made < count:
        kind = ("spatial", "suspended")[drawn % 2]
        n = int(rng.integers(6, 13))
        size = float(np.exp(rng.uniform(np.log(0.5), np.log(20.0))))
        robot = random_robot(rng, n, size, kind, pulleys=drawn % 4 == 0)
        drawn += 1
        try:  # a draw whose platform cannot be held anywhere is no test: draw again, and say so
            sample_poses(robot, 1, np.random.default_rng(0), max_angle=MAX_ANGLE)
        except WorkspaceError:
            continue
        out[f"random{made:02d} {kind[:4]} n={n} {size:.1f}m{' pulleys' if drawn % 4 == 1 else ''}"] = robot
        made += 1
    print(f"random robots: {made} of {drawn} draws hold their platform somewhere (the others are not tested)")
    return out


def accuracy(robot: CableRobot, poses: np.ndarray) -> dict:
    lengths = inverse_kinematics(robot, poses)
    result = forward_kinematics(robot, lengths)
    dp = np.linalg.norm(result.pose[:, :3] - poses[:, :3], axis=1)
    da = rotation_error(result.pose[:, 3:], poses[:, 3:])
    has_lengths = np.sqrt(np.mean((inverse_kinematics(robot, result.pose) - lengths) ** 2, axis=1)) <= fk_tolerance(
        robot
    )
    wrong = ~has_lengths if robot.n_cables == 6 else (dp > 1e-9) | (da > 1e-9)
    return dict(
        wrong=int(wrong.sum()),
        flags=int(np.sum(result.converged != has_lengths)),
        worst_p=float(dp.max()) if robot.n_cables > 6 else float("nan"),
        worst_a=float(da.max()) if robot.n_cables > 6 else float("nan"),
        starts=int(result.starts.max()),
    )


def speed(robot: CableRobot, poses: np.ndarray) -> dict:
    """Single calls through the Python API and the compiled kernel alone, cold and warm, and a batch (us)."""
    lengths = inverse_kinematics(robot, poses)
    forward_kinematics(robot, lengths[0])  # compile / warm caches
    forward_kinematics(robot, lengths[:100])
    c = LC._fk_constants(robot)
    settings = (c.rpy_home, c.z_top, LC.FK_MAX_STARTS, 100, LC._FK_STEP_TOL, c.tol)
    out = np.empty(6)
    rows = [np.ascontiguousarray(l) for l in lengths]
    cold, cold_kernel = _paired_us(
        lambda l: forward_kinematics(robot, l), lambda l: K.fk_global(*c.arrays, l, *settings, out), rows
    )
    # Warm: each solve starts from the previous pose of a smooth path (0.1 % of the frame, 0.1 deg a step).
    t = np.linspace(-0.5, 0.5, poses.shape[0])[:, None]
    scale = float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0]))
    step = np.r_[np.full(3, 1e-3 * scale), np.full(3, np.deg2rad(0.1))] * (poses.shape[0] - 1) * 0.2
    path = poses[0] + t * step
    path_lengths = inverse_kinematics(robot, path)
    pairs = list(zip(path_lengths[1:], path[:-1], strict=True))
    warm, warm_kernel = _paired_us(
        lambda lp: forward_kinematics(robot, lp[0], initial_guess=lp[1]),
        lambda lp: K.fk_warm(*c.arrays, lp[0], lp[1], True, *settings, out),
        pairs,
    )
    batch = []
    for _ in range(5):
        t0 = time.perf_counter()
        forward_kinematics(robot, lengths)
        batch.append((time.perf_counter() - t0) / lengths.shape[0] * 1e6)
    return dict(cold=cold, cold_kernel=cold_kernel, warm=warm, warm_kernel=warm_kernel, batch=float(np.median(batch)))


def scipy_baseline(robot: CableRobot, poses: np.ndarray) -> float:
    def solve(l):
        x0 = np.zeros(6)
        K.pott_box_centre(robot.frame_anchors, robot.platform_anchors, l, x0)
        return least_squares(lambda x: inverse_kinematics(robot, x) - l, x0, method="lm", xtol=1e-15, ftol=1e-15)

    return float(np.median(_times_us(solve, inverse_kinematics(robot, poses))))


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
    parser.add_argument("--speed-poses", type=int, default=1_000)
    parser.add_argument("--random-robots", type=int, default=24)
    parser.add_argument("--ik-poses", type=int, default=1_000_000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(
        f"{'robot':<40}{'n':>3}{'poses':>7}{'wrong':>6}{'flags':>6}{'worst dp m':>11}{'worst da':>10}"
        f"{'starts':>7}{'cold us':>8}{'kernel':>7}{'p99.9':>7}{'max':>7}{'warm us':>8}{'kernel':>7}{'batch us':>9}"
    )
    all_cold, all_warm, totals = [], [], np.zeros(3, int)
    for name, robot in robots(args.random_robots, rng).items():
        try:
            poses = sample_poses(robot, args.accuracy_poses, rng, max_angle=MAX_ANGLE)
        except WorkspaceError as e:
            print(f"{name:<40} skipped: {e}")
            continue
        a = accuracy(robot, poses)
        s = speed(robot, poses[: args.speed_poses])
        all_cold.append(s["cold"])
        all_warm.append(s["warm"])
        totals += [poses.shape[0], a["wrong"], a["flags"]]
        print(
            f"{name:<40}{robot.n_cables:3d}{poses.shape[0]:7d}{a['wrong']:6d}{a['flags']:6d}{a['worst_p']:11.1e}"
            f"{a['worst_a']:10.1e}{a['starts']:7d}{np.median(s['cold']):8.1f}{np.median(s['cold_kernel']):7.1f}"
            f"{np.percentile(s['cold'], 99.9):7.0f}{s['cold'].max():7.0f}{np.median(s['warm']):8.1f}"
            f"{np.median(s['warm_kernel']):7.1f}{s['batch']:9.2f}"
        )
    cold, warm = np.concatenate(all_cold), np.concatenate(all_warm)
    print(
        f"\nall {len(all_cold)} robots, {totals[0]} poses: {totals[1]} wrong poses, {totals[2]} wrong flags; "
        f"cold solve median {np.median(cold):.1f} us, 99.9th percentile {np.percentile(cold, 99.9):.0f} us, "
        f"max {cold.max():.0f} us ({cold.size} single solves); warm median {np.median(warm):.1f} us"
    )
    print(
        "(wrong: n >= 7 more than 1e-9 m / rad from the original pose, n = 6 not a pose with the lengths; "
        "'starts' is the most Levenberg-Marquardt starts one cold solve used; 'cold us' and 'warm us' are "
        "single calls through the Python API, each 'kernel' beside them the compiled solve alone on the same "
        "lengths, 'batch us' a cold batch of all the speed poses in one call, per pose; medians)"
    )

    print(
        f"\n{'robot':<14}{'FK cold us':>11}{'kernel us':>10}{'Python us':>10}{'warm us':>8}{'kernel':>7}"
        f"{'batch us':>9}{'scipy lm us':>12}{'speed-up':>9}{'IK Mposes/s':>13}"
    )
    for name in ("seed", "seed_crossed"):
        robot = CableRobot.preset(name)
        poses = sample_poses(robot, 2000, rng, max_angle=np.deg2rad(15))
        s = speed(robot, poses)
        cold, kernel = float(np.median(s["cold"])), float(np.median(s["cold_kernel"]))
        base = scipy_baseline(robot, poses[:200])
        ik = ik_throughput(robot, args.ik_poses, rng) / 1e6
        print(
            f"{name:<14}{cold:11.1f}{kernel:10.1f}{cold - kernel:10.1f}{np.median(s['warm']):8.1f}"
            f"{np.median(s['warm_kernel']):7.1f}{s['batch']:9.2f}{base:12.0f}{base / cold:8.0f}x{ik:13.1f}"
        )
    print(
        "(2000 poses: single calls cold and warm, the kernel alone on the same lengths, 'Python us' the difference; "
        f"batch: the 2000 in one call, per pose, on every core; scipy: least_squares 'lm' from Pott's box centre, "
        f"median of 200; IK over {args.ik_poses} poses, median of 5)"
    )


if __name__ == "__main__":
    main()
