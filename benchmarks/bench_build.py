"""Build benchmark: the default house plan planned, checked and simulated; the issue's targets.

Run: .venv/bin/python benchmarks/bench_build.py [--runs 3]
Targets: every brick within 1 mm and 1 deg of plan, no slack, tensions within limits, the default
plan's build (planning, checking, simulating with drawing and recording) within 10 minutes.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams

from cdpr_drake import CableRobot
from cdpr_drake.construction import lay_bricks, load_plan
from cdpr_drake.construction.checks import check_build
from cdpr_drake.construction.sequence import plan_build
from cdpr_drake.diagrams.build import build_report, simulate_build
from cdpr_drake.jobs.build import default_plan_path


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=3, help="simulations without drawing (median)")
    args = parser.parse_args()
    robot = CableRobot.preset("seed")
    plan = load_plan(default_plan_path())

    t0 = time.perf_counter()
    courses = lay_bricks(plan)
    t_layout = time.perf_counter() - t0
    t0 = time.perf_counter()
    sequence = plan_build(robot, plan)
    t_sequence = time.perf_counter() - t0
    t0 = time.perf_counter()
    check = check_build(robot, sequence)
    t_check = time.perf_counter() - t0

    rows = []
    for _ in range(args.runs):
        result = simulate_build(robot, sequence)
        rows.append(("no drawing", result))
    params = MeshcatParams()
    params.host = "localhost"
    result = simulate_build(robot, sequence, meshcat=Meshcat(params), record=True)
    rows.append(("Meshcat + recording", result))

    bricks = [len(c.bricks) for c in courses]
    print(
        f"plan {plan.name}: {sum(bricks)} bricks {bricks}, {len(sequence.moves)} moves, "
        f"{sequence.duration:.1f} s of build, {sequence.mortar_length:.3f} m of mortar"
    )
    print(f"layout {t_layout * 1e3:.0f} ms, sequence {t_sequence:.2f} s, check {t_check:.2f} s: {check.summary()}")
    print()
    print(f"{'simulation':<22}{'wall s':>8}{'sim s/wall s':>14}{'err rms mm':>12}{'err max mm':>12}"
          f"{'yaw max deg':>12}{'slack':>7}{'T min..max N':>16}")  # fmt: skip
    for name, r in rows:
        rep = build_report(r)
        print(
            f"{name:<22}{r.wall_seconds:8.1f}{rep['sim_seconds_per_wall_second']:14.2f}"
            f"{rep['placement_error_rms_m'] * 1e3:12.3f}{rep['placement_error_max_m'] * 1e3:12.3f}"
            f"{np.degrees(rep['yaw_error_max_rad']):12.3f}{rep['slack_events']:7d}"
            f"{rep['min_tension_n']:8.2f}..{rep['max_tension_n']:.2f}"
        )
    walls = [r.wall_seconds for name, r in rows if name == "no drawing"]
    drawn = rows[-1][1].wall_seconds
    total = t_sequence + t_check + drawn
    print(
        f"(no drawing: median of {len(walls)} runs {statistics.median(walls):.1f} s; the whole job with drawing "
        f"and recording, as `make demo` runs it: {total:.1f} s plus plots [target <= 600 s])"
    )


if __name__ == "__main__":
    main()
