"""Every robot simulated on the defaults (issue 24's acceptance): presets, CASPR models, random robots.

Each robot is written as a bare robot file (geometry, mass, tension limits: every
winch field dropped, so the winches are sized from the robot) and read back; it
runs a straight move of 2 % of its frame's diagonal in 3 s (held 0.5 s at both
ends) from a pose where its cables hold the platform
(:func:`cdpr_drake.planning.trajectories.workspace_move`), on the default settings (the control rate
too: ``control_period: auto``), with each controller, after the checks ``cdpr-drake simulate`` makes (the
move against the robot's limits, the loop at the move's poses). Pass: no slack
cable, RMS position error <= 2e-4 of the diagonal and max <= 1e-3. Random
robots whose cables hold the platform nowhere in their frame are drawn again
(as in bench_kinematics.py).

A second generator draws irregular robots (issue 39's): frame anchors scattered in a box, platform anchors
scattered in an irregular platform, 7 to 12 cables, 0.5 to 4 m frames, 1 to 10 kg, tensions from 5 % to
25 times the weight (:func:`cdpr_drake.model.random_robots.irregular_robot`), draw k from seed k (drawn
again from the same generator until its cables hold the platform somewhere with a capacity margin of 5 %
of its weight). Each group has its own summary line.

    python benchmarks/bench_every_robot.py [--random 24] [--irregular 24] [--controllers pid,computed_torque]
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time

import numpy as np

from cdpr_drake import CableRobot
from cdpr_drake.common.errors import CdprError
from cdpr_drake.diagrams.loop import build_diagram
from cdpr_drake.diagrams.simulation import run
from cdpr_drake.model.presets import PRESETS, caspr_reference_dir
from cdpr_drake.model.random_robots import irregular_robot, random_robot
from cdpr_drake.model.robot_files import robot_to_dict
from cdpr_drake.model.winch_sizing import WINCH_FIELDS
from cdpr_drake.planning.checks import check_trajectory
from cdpr_drake.planning.trajectories import holding_pose, workspace_move
from cdpr_drake.settings.controllers import controller_names
from cdpr_drake.settings.simulation import SimulationConfig

SHORT = {"computed_torque": "ct"}
"""The table's short column names of the controllers (others are shown by their registry names)."""
RMS_LIMIT = 2e-4
MAX_LIMIT = 1e-3


def bare(robot: CableRobot) -> CableRobot:
    """The robot as a file with only its geometry, mass and tension limits would give it."""
    data = robot_to_dict(robot)
    for name in WINCH_FIELDS:
        data.pop(name, None)
    return CableRobot.from_dict(data, robot.name)


def caspr_robots() -> list[CableRobot]:
    root = caspr_reference_dir()
    out = []
    for folder in sorted(glob.glob(os.path.join(root, "*", ""))):
        bodies = glob.glob(os.path.join(folder, "*bodies*.xml"))
        cables = glob.glob(os.path.join(folder, "*cables*.xml"))
        if bodies and cables:
            name = os.path.basename(os.path.dirname(folder))
            out.append(CableRobot.from_caspr(bodies[0], cables[0]).replace(name=f"caspr:{name}"))
    return out


def random_robots(count: int, seed: int = 2024) -> list[CableRobot]:
    """``count`` random robots (spatial and suspended alternately, 0.5 to 20 m, 6 to 12 cables, a quarter with
    pulleys) whose cables hold the platform somewhere."""
    rng = np.random.default_rng(seed)
    out: list[CableRobot] = []
    draws = 0
    while len(out) < count:
        draws += 1
        kind = ("spatial", "suspended")[len(out) % 2]
        size = float(np.exp(rng.uniform(np.log(0.5), np.log(20.0))))
        n = int(rng.integers(6, 13))
        robot = random_robot(rng, n, size, kind, pulleys=len(out) % 4 == 3)
        try:
            holding_pose(robot)
        except CdprError:
            continue
        out.append(
            robot.replace(
                name=f"random{len(out):02d} {kind[:4]} n={n} {size:.1f}m{' pulleys' if len(out) % 4 == 3 else ''}"
            )
        )
    print(f"random robots: {count} of {draws} draws hold their platform somewhere (the others are not tested)")
    return out


def irregular_robots(count: int) -> list[CableRobot]:
    """Draws 0 .. ``count`` - 1 of the irregular generator, draw k from seed k, each drawn again from its own
    generator until its cables hold the platform somewhere."""
    out = []
    for k in range(count):
        rng = np.random.default_rng(k)
        while True:
            robot = irregular_robot(rng)
            try:
                holding_pose(robot)
                break
            except CdprError:
                continue
        size = float(np.linalg.norm(np.ptp(robot.frame_anchors, axis=0)))
        out.append(robot.replace(name=f"irregular{k:02d} n={robot.n_cables} {size:.1f}m {robot.mass:.1f}kg"))
    return out


def simulate(robot: CableRobot, controller: str) -> dict:
    diag = float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0]))
    row = {"robot": robot.name, "controller": controller, "diag": diag}
    try:
        traj = workspace_move(robot, 0.02, 3.0, 0.5)
        report = check_trajectory(robot, traj, "task", loop_bandwidth_hz=None)  # as `cdpr-drake simulate` does
        if not report.ok:
            row["refused"] = f"the move breaks the robot's limits: {report.violations[0]}"
            return row
        start = time.perf_counter()
        station = build_diagram(robot, traj, SimulationConfig(controller=controller), space="task")
        row["setup_s"] = time.perf_counter() - start
    except CdprError as e:
        row["refused"] = str(e)
        return row
    m = run(station).metrics
    loop = m["loop"]
    row.update(
        rms=m["rms_position_error_m"] / diag,
        max=m["max_position_error_m"] / diag,
        slack=m["slack_events"],
        wall=m["wall_seconds"],
        step=station.config.time_step,
        rate=1.0 / station.config.control_period,
        margin=loop["gain_margin"],
        zeta_platform=loop["platform_damping_min"],
        zeta_other=loop["other_damping_min"],
        least_hz=loop["least_damped_hz"],
        met=loop["targets_met"],
    )
    row["ok"] = row["slack"] == 0 and row["rms"] <= RMS_LIMIT and row["max"] <= MAX_LIMIT
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=24)
    parser.add_argument("--irregular", type=int, default=24)
    parser.add_argument("--controllers", default=",".join(controller_names()))
    args = parser.parse_args()
    robots = [CableRobot.preset(name) for name in PRESETS]
    if os.path.isdir(caspr_reference_dir()):
        robots += caspr_robots()
    else:
        print(f"CASPR models not found at {caspr_reference_dir()}: the CASPR rows are left out")
    robots += random_robots(args.random)
    robots += irregular_robots(args.irregular)
    print(
        f"{'robot':38s} {'ctl':4s} {'diag m':>7s} {'rms/diag':>9s} {'max/diag':>9s} {'slack':>5s} {'rate Hz':>7s} "
        f"{'step ms':>7s} "
        f"{'margin':>6s} {'zeta_p':>6s} {'zeta_o':>6s} {'least Hz':>8s} {'targets':>7s} {'wall s':>6s}  pass"
    )
    rows = []
    for robot in robots:
        for controller in args.controllers.split(","):
            row = simulate(bare(robot), controller)
            rows.append(row)
            ctl = SHORT.get(controller, controller)
            if "refused" in row:
                print(f"{row['robot']:38s} {ctl:4s} {row['diag']:7.2f} REFUSED: {row['refused']}")
            else:
                errors = (
                    f"{row['rms']:9.1e} {row['max']:9.1e} {row['slack']:5d} {row['rate']:7.0f} {row['step'] * 1e3:7.3g}"
                )
                loop = (
                    f"{row['margin']:6.2f} {row['zeta_platform']:6.3f} {row['zeta_other']:6.3f} {row['least_hz']:8.1f}"
                )
                verdict = f"{'met' if row['met'] else 'missed':>7s} {row['wall']:6.1f}  {'yes' if row['ok'] else 'NO'}"
                print(f"{row['robot']:38s} {ctl:4s} {row['diag']:7.2f} {errors} {loop} {verdict}")
            sys.stdout.flush()
    groups = {
        "presets, CASPR and random": lambda r: not r["robot"].startswith("irregular"),
        "irregular": lambda r: r["robot"].startswith("irregular"),
    }
    for group, member in groups.items():
        for controller in args.controllers.split(","):
            mine = [r for r in rows if r["controller"] == controller and member(r)]
            if not mine:
                continue
            ok = sum(bool(r.get("ok")) for r in mine)
            refused = sum("refused" in r for r in mine)
            met = sum(bool(r.get("met")) for r in mine)
            rates = sorted({round(r["rate"]) for r in mine if "rate" in r})
            print(
                f"{group}, {controller}: {ok} of {len(mine)} robots pass (RMS <= {RMS_LIMIT:g}, max <= "
                f"{MAX_LIMIT:g} of the diagonal, no slack); {refused} refused before the run; damping and margin "
                f"targets met on {met}; rates taken: {', '.join(f'{r:g} Hz' for r in rates)}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
