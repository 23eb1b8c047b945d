"""Calibration study over random cases: local minima, anchor accuracy, time.

Run: .venv/bin/python benchmarks/calibration_study.py [--cases 54]

Cases cycle through the robots seed, seed_crossed and ipanema2 (when ../shared is present), anchor
errors of 2, 5 and 10 mm (sigma), reading noise uniform in 0.01..0.1 mm, 30 to 60 random poses with
|angles| <= 10 deg, and three-laser rigs: the built-in one, and random rigs (three lasers anywhere on
the bottom face, tilted 10 to 40 deg in random azimuths). The data model: the robot holds each pose
with every cable taut, the encoders read its true cable lengths there, the lasers their distances
(cdpr_drake.calibration.simulate_laser_measurements). A local minimum is a fit whose anchors end more
than 0.5 mm from the truth after removing the gauge motion (fit_ok should then be False). Then the
paper's 1-laser 3-DoF case and pose selection on the seed robot.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cdpr_drake import CableRobot
from cdpr_drake import calibration as cal
from cdpr_drake.statics.workspace import sample_poses


def anchor_rms(estimated: np.ndarray, true: np.ndarray) -> float:
    aligned = cal.align_frame(estimated, true)
    return float(np.sqrt(np.mean(np.sum((aligned - true) ** 2, axis=1))))


def one_case(robot, error, count, noise, rig, rng, select=False, fixed=False, commanded_start=True):
    true = robot.replace(frame_anchors=robot.frame_anchors + rng.normal(0, error, robot.frame_anchors.shape))
    if select:
        candidates = sample_poses(robot, 10 * count, rng, max_angle=np.deg2rad(10))
        poses = candidates[cal.select_poses(robot, candidates, count, rig)]
    else:
        poses = sample_poses(robot, count, rng, max_angle=np.deg2rad(10))
    if fixed:
        poses[:, 3:] = 0.0
    # The robot holds poses near those it was sent to: off by the anchor error and 2 deg (sigma).
    held = poses + np.c_[rng.normal(0, error, (len(poses), 3)), rng.normal(0, np.deg2rad(2), (len(poses), 3))]
    if fixed:
        held[:, 3:] = 0.0
    L, d = cal.simulate_laser_measurements(true, held, rig, noise_std=noise, rng=rng)
    t0 = time.perf_counter()
    start = poses if commanded_start else None
    result = cal.calibrate_laser_plane(robot, L, d, rig, fixed_orientation=fixed, initial_poses=start)
    return dict(
        anchor=anchor_rms(result.robot.frame_anchors, true.frame_anchors),
        seconds=time.perf_counter() - t0,
        fit_ok=result.fit_ok,
        evaluations=result.iterations,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", type=int, default=54)
    args = parser.parse_args()
    robots = {name: CableRobot.preset(name) for name in ("seed", "seed_crossed")}
    try:
        robots["ipanema2"] = CableRobot.preset("ipanema2")
    except Exception as e:  # the CASPR files live in ../shared
        print(f"skipping ipanema2: {e}")
    for commanded_start in (True, False):
        study(robots, args.cases, commanded_start)
    tail(robots)


def study(robots: dict, cases: int, commanded_start: bool) -> None:
    rng = np.random.default_rng(0)
    rows = []
    for case in range(cases):
        name = list(robots)[case % len(robots)]
        robot = robots[name]
        error = (2e-3, 5e-3, 10e-3)[(case // len(robots)) % 3]
        rig_kind = "built-in" if case % 2 == 0 else "random"
        rig = cal.laser_rig("three", robot) if rig_kind == "built-in" else cal.random_laser_rig(robot, rng)
        noise, count = float(rng.uniform(1e-5, 1e-4)), int(rng.integers(30, 61))
        r = one_case(robot, error, count, noise, rig, rng, commanded_start=commanded_start)
        rows.append(dict(robot=name, error=error, rig=rig_kind, noise=noise, poses=count, **r))
    start = "the commanded poses" if commanded_start else "the nominal FK poses (no commanded poses given)"
    print(f"\nthree lasers, 6-DoF, started from {start}:")
    print(
        f"{'robot':<14}{'error mm':>9}{'cases':>6}{'local min':>10}{'flag wrong':>11}"
        f"{'median mm':>10}{'worst ok mm':>12}{'median s':>9}{'worst s':>8}"
    )
    for name in robots:
        for error in (2e-3, 5e-3, 10e-3):
            sub = [r for r in rows if r["robot"] == name and r["error"] == error]
            if not sub:
                continue
            anchors = np.array([r["anchor"] for r in sub]) * 1e3
            ok = np.array([r["anchor"] < 0.5e-3 for r in sub])
            flags = sum(r["fit_ok"] != (r["anchor"] < 0.5e-3) for r in sub)
            secs = np.array([r["seconds"] for r in sub])
            print(
                f"{name:<14}{error * 1e3:9.0f}{len(sub):6d}{int((~ok).sum()):10d}{flags:11d}{np.median(anchors):10.3f}"
                f"{anchors[ok].max() if ok.any() else float('nan'):12.3f}{np.median(secs):9.2f}{secs.max():8.2f}"
            )
    anchors = np.array([r["anchor"] for r in rows]) * 1e3
    good = anchors[anchors < 0.5]
    worst_good = good.max() if good.size else float("nan")
    bad = [r for r in rows if r["anchor"] >= 0.5e-3]
    flags = sum(r["fit_ok"] != (r["anchor"] < 0.5e-3) for r in rows)
    secs = np.array([r["seconds"] for r in rows])
    print(
        f"\nall {len(rows)} three-laser 6-DoF cases: {len(bad)} local minima (anchors > 0.5 mm off), {flags} wrong "
        f"fit_ok flags; anchor error median {np.median(anchors):.3f} mm, worst of the good fits "
        f"{worst_good:.3f} mm; time median {np.median(secs):.2f} s, worst {secs.max():.2f} s"
    )
    for r in bad:
        print(
            f"  local minimum: {r['robot']}, {r['error'] * 1e3:.0f} mm, {r['rig']} rig, {r['poses']} poses, "
            f"noise {r['noise'] * 1e3:.3f} mm -> anchors {r['anchor'] * 1e3:.1f} mm off, fit_ok {r['fit_ok']}"
        )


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
