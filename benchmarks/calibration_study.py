"""Calibration study: why the paper's single laser failed on the 6-DoF robot, and the fix.

Run: .venv/bin/python benchmarks/calibration_study.py [--seeds 5]
Seed robot, 5 mm frame-anchor errors, 0.05 mm laser noise, 60 poses per
calibration; medians over the seeds. Anchor errors after removing the gauge
motion (x, y, yaw); pose errors on 200 other workspace poses.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cdpr_drake import CableRobot, inverse_kinematics
from cdpr_drake import calibration as cal
from cdpr_drake.workspace import sample_poses


def one_case(nominal, true, poses, lasers, fixed, rng, test):
    if fixed:
        poses = poses.copy()
        poses[:, 3:] = 0.0
    L = inverse_kinematics(nominal, poses)
    d = cal.simulate_laser_measurements(
        true, L, lasers, noise_std=5e-5, rng=rng, fixed_orientation=fixed, commanded_poses=poses
    )
    t0 = time.perf_counter()
    res = cal.calibrate_laser_plane(nominal, L, d, lasers, fixed_orientation=fixed)
    seconds = time.perf_counter() - t0
    aligned = cal.align_frame(res.robot.frame_anchors, true.frame_anchors)
    anchor = float(np.sqrt(np.mean(np.sum((aligned - true.frame_anchors) ** 2, axis=1))))
    before = cal.pose_errors(nominal, true, test).mean()
    after = cal.pose_errors(res.robot.replace(frame_anchors=aligned), true, test).mean()
    return anchor, 1 - after / before, res.report, seconds, res.fit_ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    nominal = CableRobot.preset("seed")
    rows = {}
    for seed in range(args.seeds):
        rng = np.random.default_rng(seed)
        true = nominal.replace(frame_anchors=nominal.frame_anchors + rng.normal(0, 5e-3, (8, 3)))
        poses = sample_poses(nominal, 60, rng, max_angle=np.deg2rad(2))
        test = sample_poses(nominal, 200, rng, max_angle=np.deg2rad(1))
        for name, rig, fixed in [
            ("one laser, 6-DoF (the paper's failure)", "one", False),
            ("one laser, 3-DoF (orientation held)", "one", True),
            ("three lasers, 6-DoF (the fix)", "three", False),
        ]:
            rows.setdefault(name, []).append(
                one_case(nominal, true, poses, cal.laser_rig(rig, nominal), fixed, rng, test)
            )
    print(
        f"{'case':<42}{'anchor RMS mm':>14}{'worst mm':>10}{'pose err. cut':>14}{'rank':>9}{'cond':>8}"
        f"{'O1':>8}{'s':>6}{'fits ok':>9}"
    )
    for name, results in rows.items():
        anchors = np.array([r[0] for r in results]) * 1e3
        cuts = np.array([r[1] for r in results]) * 100
        rep = results[0][2]
        print(
            f"{name:<42}{np.median(anchors):14.3f}{anchors.max():10.3f}{np.median(cuts):13.1f}%"
            f"{rep.rank:>5}/{rep.parameters:<3}{rep.condition_number:8.0f}{rep.observability_index:8.3f}"
            f"{np.median([r[3] for r in results]):6.1f}{sum(r[4] for r in results):>6}/{len(results)}"
        )
    print(
        f"(medians over {args.seeds} seeds; 'pose err. cut' is the mean pose-error reduction; rank / parameters "
        "of the identification Jacobian, the 3 missing directions being the gauge x, y, yaw)"
    )

    # Pose selection: greedy on the observability index against random picks from the same candidates.
    rng = np.random.default_rng(100)
    candidates = sample_poses(nominal, 400, rng, max_angle=np.deg2rad(2))
    lasers = cal.laser_rig("three", nominal)
    greedy = cal.select_poses(nominal, candidates, 20, lasers)
    o_greedy = observability(nominal, candidates[greedy], lasers)
    o_random = [observability(nominal, candidates[rng.choice(400, 20, replace=False)], lasers) for _ in range(20)]
    print(
        f"\npose selection, 20 of 400 candidates, three lasers: observability index greedy {o_greedy:.3f}, "
        f"random median {np.median(o_random):.3f} (best of 20 random {max(o_random):.3f})"
    )


def observability(nominal, poses, lasers) -> float:
    L = inverse_kinematics(nominal, poses)
    d = cal.laser_readings(poses, lasers, cal.BASE_PLANE)
    problem = cal._LaserProblem(
        nominal, L, d, lasers, cal.BASE_PLANE, cal._Layout(("frame_anchors",), 8, 3), 1.0, False
    )
    _, J = problem.evaluate(np.zeros(24), True)
    return cal.identifiability(J[: L.shape[0] * 3], 3, L.shape[0]).observability_index


if __name__ == "__main__":
    main()
