"""Build benchmark: the default house plan planned, checked and simulated; the issue's targets.

Run: .venv/bin/python benchmarks/bench_build.py [--runs 3]
Targets: every brick within 1 mm and 1 deg of plan, no slack, tensions within limits, the default
plan's build (planning, checking, simulating with drawing and recording) within 10 minutes, and (issue
30) the robot's build time, timed optimally, at least 30 % shorter than by hand.

    .venv/bin/python benchmarks/bench_build.py --building [--compare-bricks 24]

the building-scale job (issue 16): the `building` robot lays examples/plan_house_full.yaml with sagging
cables. Targets: every brick within 1 mm and 1 deg with the catenary plant, no slack, tensions within
limits; >= 300 bricks per hour of robot time (issue 30: the moves timed optimally, 210 by hand); the
whole job within 15 minutes. It also prints where the
bricks land when the build is planned with straight cables but the cables sag (statically for every
brick, and simulated for the first ``--compare-bricks``), the sag at the worst pose, the catenary
kernel's cost per cable per step and the station's real-time factor with either cable law.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from numba import njit
from pydrake.geometry import Meshcat, MeshcatParams

from cdpr_drake import CableRobot
from cdpr_drake.cables.catenary import catenary_solve
from cdpr_drake.cables.sag import sag_forward_kinematics
from cdpr_drake.cables.winch_law import nominal_unstretched_length
from cdpr_drake.construction import lay_bricks, load_plan
from cdpr_drake.construction.checks import check_build, plan_and_check
from cdpr_drake.construction.plan import default_plan_path
from cdpr_drake.construction.sequence import plan_build
from cdpr_drake.diagrams.construction import build_report, simulate_build
from cdpr_drake.diagrams.loop import build_diagram
from cdpr_drake.diagrams.simulation import run
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.planning.trajectories import stop_and_go_path
from cdpr_drake.settings.simulation import default_settings
from cdpr_drake.statics import gravity_wrench, tension_distribution


@njit(cache=True)
def _warm_steps(h, v, L0, EA, w, steps, dh):
    """A simulation's use of the kernel: one cable, its platform end moving dh (m) a step, warm-started."""
    out = np.empty(2)
    H, V = -1.0, 0.0
    total = 0
    for k in range(steps):
        total += catenary_solve(h + k * dh, v, L0, EA, w, H, V, out)
        H, V = out[0], out[1]
    return total


def _kernel_cost() -> tuple[float, float]:
    """(us per warm-started catenary solve, mean iterations): a 13 m cable moving 2 mm per step (1 m/s)."""
    _warm_steps(10.0, -5.0, 11.2, 1.5e6, 1.28, 10, 1e-6)
    steps = 200_000
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        iterations = _warm_steps(10.0, -5.0, 11.2, 1.5e6, 1.28, steps, 2e-3 / steps * 100)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) / steps * 1e6, iterations / steps


def _station_rtf(robot: CableRobot, config, runs: int = 3) -> dict[str, float]:
    """Median real-time factor of a 20 s move across the house, without drawing, with either cable law."""
    poses = np.array([[0.5, 1.5, 2.0, 0, 0, 0], [4.5, -3.5, 0.6, 0, 0, 0], [-4.5, 3.5, 0.6, 0, 0, 0]])
    traj = stop_and_go_path(np.vstack([poses, poses[:1]]), np.array([0.0, 6.0, 14.0, 20.0]))
    out = {}
    for model in ("straight", "catenary"):
        cfg = config.replace(nominal_cable_model=model, plant={"cable_model": model})
        walls = []
        for _ in range(runs):
            station = build_diagram(robot, traj, cfg)
            t0 = time.perf_counter()
            run(station)
            walls.append(time.perf_counter() - t0)
        out[model] = 20.0 / statistics.median(walls)
    return out


def building(compare_bricks: int) -> None:
    robot = CableRobot.preset("building")
    plan = load_plan(os.path.join(os.path.dirname(default_plan_path()), "plan_house_full.yaml"))
    config = default_settings(robot, build=True)
    wall0 = time.perf_counter()
    sequence, check = plan_and_check(robot, plan, cable_model="catenary")
    t_plan = time.perf_counter() - wall0
    hand = plan_build(robot, plan, timing="hand")
    result = simulate_build(robot, sequence, config)
    wall = time.perf_counter() - wall0
    rep = build_report(result)
    bricks = len(sequence.bricks)
    per_hour = 3600 * rep["bricks_placed"] / rep["sim_seconds"]
    sag = check.report.max_sag
    print(
        f"plan {plan.name}: {bricks} bricks {[len(c.bricks) for c in sequence.courses]}, "
        f"{sequence.duration:.0f} s of robot time, {sequence.mortar_length:.1f} m of mortar"
    )
    print(f"planning and checking (catenary) {t_plan:.1f} s: {check.summary()}")
    print(
        f"catenary plant, catenary plan: placement error RMS {rep['placement_error_rms_m'] * 1e3:.3f} mm, max "
        f"{rep['placement_error_max_m'] * 1e3:.3f} mm [<= 1 mm], yaw max {np.degrees(rep['yaw_error_max_rad']):.3f} "
        f"deg [<= 1 deg], slack events {rep['slack_events']} [0], tensions {rep['min_tension_n']:.1f}.."
        f"{rep['max_tension_n']:.1f} N [{robot.f_min.min():.0f}..{robot.f_max.max():.0f}]"
    )
    print(
        f"throughput: {per_hour:.0f} bricks per hour of robot time [>= 300; by hand "
        f"{3600 * bricks / hand.duration:.0f}; a mason 40-60, SAM100 about 375, Hadrian X 174 on average in "
        "2020, 300 sustained in 2023 tests]"
    )
    print(
        f"whole job (plan, check, simulate without drawing): {wall:.0f} s [<= 900 s]; simulation "
        f"{result.wall_seconds:.0f} s, {rep['sim_seconds_per_wall_second']:.1f} simulated s per wall s"
    )
    print(f"sag at the worst pose of the build (the largest of any cable at any checked sample): {sag * 1e3:.0f} mm")

    # Planned with straight cables, the cables sagging: where the platform settles over each brick.
    placing = np.array([m.pose1 for m in sequence.moves if m.kind == "settle"])
    masses = sequence.payload.mass
    errors = []
    for pose, mass in zip(placing, masses, strict=True):
        w = gravity_wrench(robot, pose, mass, sequence.p_PoBo_P)
        f = tension_distribution(robot, pose, w, "qp", compute_violation=False).tensions
        L0 = nominal_unstretched_length(inverse_kinematics(robot, pose), f, robot.cable_EA)
        fk = sag_forward_kinematics(robot, L0, wrench=w, initial_guess=pose)
        errors.append(np.linalg.norm(fk.pose[:3] - pose[:3]))
    errors = np.array(errors)
    print(
        f"planned straight, cables sagging (static equilibrium over every brick): bricks land "
        f"{np.mean(errors) * 1e3:.1f} mm off on average, up to {errors.max() * 1e3:.1f} mm"
    )
    if compare_bricks > 0:
        k = min(compare_bricks, bricks)
        t_end = float(sequence.release_times[k - 1]) + 1.0
        straight = simulate_build(robot, sequence, config.replace(nominal_cable_model="straight"), t_final=t_end)
        sr = build_report(straight)
        print(
            f"planned straight, simulated sagging (first {k} bricks): placement error RMS "
            f"{sr['placement_error_rms_m'] * 1e3:.1f} mm, max {sr['placement_error_max_m'] * 1e3:.1f} mm"
        )
    us, iters = _kernel_cost()
    print(f"catenary kernel: {us:.3f} us per cable per step warm-started ({iters:.2f} Newton iterations)")
    rtf = _station_rtf(robot, config)
    print(
        f"station real-time factor without drawing (median of 3, 20 s move): straight {rtf['straight']:.1f}, "
        f"catenary {rtf['catenary']:.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=3, help="simulations without drawing (median)")
    parser.add_argument("--building", action="store_true", help="the building-scale job instead")
    parser.add_argument(
        "--compare-bricks", type=int, default=24, help="with --building: bricks simulated planned straight"
    )
    args = parser.parse_args()
    if args.building:
        building(args.compare_bricks)
        return
    robot = CableRobot.preset("seed")
    plan = load_plan(default_plan_path())

    t0 = time.perf_counter()
    courses = lay_bricks(plan)
    t_layout = time.perf_counter() - t0
    t0 = time.perf_counter()
    sequence = plan_build(robot, plan)
    t_sequence = time.perf_counter() - t0
    hand = plan_build(robot, plan, timing="hand")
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
    shorter = 1 - sequence.duration / hand.duration
    print(
        f"robot's build time: {sequence.duration:.1f} s timed optimally, {hand.duration:.1f} s by hand: "
        f"{100 * shorter:.0f} % shorter [>= 30 %]"
    )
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
