"""Calibration study over random cases (issue 29's acceptance): local minima, anchor accuracy, flags, time.

Run: .venv/bin/python benchmarks/calibration_study.py [--cases 100]

Cases cycle through the robots seed, seed_crossed, ipanema2, cogiro and random robots of 8 to 12 cables
(spatial and suspended, 0.5 to 20 m); anchor errors uniform in 2..10 mm (sigma), encoder zero offsets
uniform in +-5 mm (calibrated with the anchors), laser noise uniform in 0.01..0.1 mm, 30 to 60 random poses
with |angles| <= 10 deg, held off them by the anchor error and 2 deg (sigma), random three-laser rigs
(anywhere on the bottom face, tilted 10 to 40 deg). The data model: the robot holds each pose with every
cable taut, the encoders read its true cable lengths there less their offsets, the lasers their distances
(cdpr_drake.calibration.simulate_laser_measurements). Every fit is started from the nominal model's FK
poses only (no commanded poses) and told the sensors' noise (the lasers' as drawn; the encoders a
micrometre for laser-plane). Self-calibration: the same cases without lasers, the encoders with noise
uniform in 1..10 um (stated), and again with exact encoders, where any fit off the truth is a local
minimum. A local minimum is a fit whose anchors end more than 0.5 mm from the truth
after removing the gauge motion; a flag is wrong when fit_ok says otherwise. Then the paper's 1-laser
3-DoF case and pose selection on the seed robot.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cdpr_drake import CableRobot
from cdpr_drake import calibration as cal
from cdpr_drake.model.random_robots import random_robot
from cdpr_drake.statics.workspace import sample_poses

LOCAL_MINIMUM_M = 0.5e-3
ROBOTS = ("seed", "seed_crossed", "ipanema2", "cogiro", "random")


def anchor_rms(estimated: np.ndarray, true: np.ndarray, dims: str = "planar") -> float:
    aligned = cal.align_frame(estimated, true, dims)
    return float(np.sqrt(np.mean(np.sum((aligned - true) ** 2, axis=1))))


def make_case(case: int, presets: dict) -> dict:
    rng = np.random.default_rng(1000 + case)
    name = ROBOTS[case % len(ROBOTS)]
    if name == "random":
        size = float(np.exp(rng.uniform(np.log(0.5), np.log(20))))
        robot = random_robot(rng, int(rng.integers(8, 13)), size, ("spatial", "suspended")[(case // 5) % 2])
    else:
        robot = presets[name]
    error = float(rng.uniform(2e-3, 10e-3))
    offsets = rng.uniform(-5e-3, 5e-3, robot.n_cables)
    noise, count = float(rng.uniform(1e-5, 1e-4)), int(rng.integers(30, 61))
    rig = cal.random_laser_rig(robot, rng)
    true = robot.replace(frame_anchors=robot.frame_anchors + rng.normal(0, error, robot.frame_anchors.shape))
    poses = sample_poses(robot, count, rng, max_angle=np.deg2rad(10))
    held = poses + np.c_[rng.normal(0, error, (count, 3)), rng.normal(0, np.deg2rad(2), (count, 3))]
    encoder = float(rng.uniform(1e-6, 1e-5))
    return dict(name=name, robot=robot, true=true, error=error, offsets=offsets, noise=noise, count=count,
                rig=rig, held=held, encoder=encoder, rng=rng)  # fmt: skip


def laser_case(c: dict) -> dict:
    L, d = cal.simulate_laser_measurements(
        c["true"], c["held"], c["rig"], noise_std=c["noise"], rng=c["rng"], length_offsets=c["offsets"]
    )
    t0 = time.perf_counter()
    result = cal.calibrate_laser_plane(
        c["robot"], L, d, c["rig"], parameters=("frame_anchors", "length_offsets"), reading_noise=c["noise"],
        length_noise=1e-6,
    )  # fmt: skip
    seconds = time.perf_counter() - t0
    return dict(anchor=anchor_rms(result.robot.frame_anchors, c["true"].frame_anchors), seconds=seconds,
                fit_ok=result.fit_ok, starts=result.starts_tried)  # fmt: skip


def self_case(c: dict, exact: bool = False) -> dict:
    encoder = 0.0 if exact else c["encoder"]
    L, _ = cal.simulate_laser_measurements(
        c["true"], c["held"], [], rng=c["rng"], length_offsets=c["offsets"], length_noise_std=encoder
    )
    t0 = time.perf_counter()
    result = cal.calibrate_self(c["robot"], L, length_noise=max(encoder, 1e-6))
    seconds = time.perf_counter() - t0
    return dict(anchor=anchor_rms(result.robot.frame_anchors, c["true"].frame_anchors, "spatial"),
                seconds=seconds, fit_ok=result.fit_ok, starts=result.starts_tried)  # fmt: skip


def study(title: str, rows: list[dict]) -> None:
    print(f"\n{title}")
    print(f"{'robot':<14}{'cases':>6}{'local min':>10}{'flag wrong':>11}{'median mm':>10}{'worst mm':>9}"
          f"{'median s':>9}{'worst s':>8}{'starts':>7}")  # fmt: skip
    for name in ROBOTS + ("all",):
        sub = [r for r in rows if name in ("all", r["robot"])]
        anchors = np.array([r["anchor"] for r in sub]) * 1e3
        local = anchors > LOCAL_MINIMUM_M * 1e3
        wrong = sum(r["fit_ok"] == (r["anchor"] > LOCAL_MINIMUM_M) for r in sub)
        secs = np.array([r["seconds"] for r in sub])
        starts = np.mean([r["starts"] for r in sub])
        print(f"{name:<14}{len(sub):6d}{int(local.sum()):10d}{wrong:11d}{np.median(anchors):10.4f}{anchors.max():9.4f}"
              f"{np.median(secs):9.2f}{secs.max():8.2f}{starts:7.2f}")  # fmt: skip
    for r in rows:
        if r["anchor"] > 0.2e-3 or not r["fit_ok"]:
            print(f"  case {r['case']}: {r['robot']}, anchors {r['anchor'] * 1e3:.3f} mm off, fit_ok {r['fit_ok']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", type=int, default=100)
    args = parser.parse_args()
    presets = {name: CableRobot.preset(name) for name in ROBOTS[:-1]}
    for title, run in (
        ("laser-plane (three random lasers, anchors and encoder offsets), from nominal FK poses only:", laser_case),
        ("self-calibration (lengths alone, anchors and encoder offsets), from nominal FK poses only:", self_case),
        ("the same, exact encoders (the global minimum is the truth):", lambda c: self_case(c, exact=True)),
    ):
        rows = []
        for case in range(args.cases):
            c = make_case(case, presets)
            rows.append(dict(case=case, robot=c["name"], **run(c)))
        study(title, rows)
    tail(presets)


def one_case(robot, error, count, noise, rig, rng, select=False, fixed=False):
    true = robot.replace(frame_anchors=robot.frame_anchors + rng.normal(0, error, robot.frame_anchors.shape))
    if select:
        candidates = sample_poses(robot, 10 * count, rng, max_angle=np.deg2rad(10))
        poses = candidates[cal.select_poses(robot, candidates, count, rig)]
    else:
        poses = sample_poses(robot, count, rng, max_angle=np.deg2rad(10))
    if fixed:
        poses[:, 3:] = 0.0
    held = poses + np.c_[rng.normal(0, error, (len(poses), 3)), rng.normal(0, np.deg2rad(2), (len(poses), 3))]
    if fixed:
        held[:, 3:] = 0.0
    L, d = cal.simulate_laser_measurements(true, held, rig, noise_std=noise, rng=rng)
    result = cal.calibrate_laser_plane(
        robot, L, d, rig, fixed_orientation=fixed, reading_noise=noise, length_noise=1e-6
    )
    return dict(anchor=anchor_rms(result.robot.frame_anchors, true.frame_anchors), fit_ok=result.fit_ok)


def tail(robots: dict) -> None:
    print()
    seed = robots["seed"]
    rig = cal.laser_rig("three", seed)
    plain = [one_case(seed, 5e-3, 30, 5e-5, rig, np.random.default_rng(100 + i)) for i in range(8)]
    chosen = [one_case(seed, 5e-3, 30, 5e-5, rig, np.random.default_rng(100 + i), select=True) for i in range(8)]
    for label, results in (("30 random poses", plain), ("30 selected poses (select_poses)", chosen)):
        a = np.array([r["anchor"] for r in results]) * 1e3
        print(
            f"seed, 5 mm, 0.05 mm noise, {label:<34}: anchor error median {np.median(a):.3f} mm, worst {a.max():.3f} mm"
        )
    paper = [
        one_case(seed, 2e-3, 40, 5e-5, cal.laser_rig("one", seed), np.random.default_rng(200 + i), fixed=True)
        for i in range(5)
    ]
    a = np.array([r["anchor"] for r in paper]) * 1e3
    print(
        f"the paper's case, one laser, 3-DoF (orientation held), 2 mm: anchor error median {np.median(a):.3f} mm, "
        f"worst {a.max():.3f} mm, fits ok {sum(r['fit_ok'] for r in paper)}/5"
    )


if __name__ == "__main__":
    main()
