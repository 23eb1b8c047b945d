"""The ``cdpr-drake`` command: parses arguments, calls a job (:mod:`cdpr_drake.jobs`) and prints.

Errors a user can cause are printed as one line starting with ``error:``
(exit status 2); ``--verbose`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import json
import os
import signal
import sys
import textwrap
import threading
import traceback
import warnings
from collections.abc import Callable, Sequence

import numpy as np

from cdpr_drake.common import interrupts
from cdpr_drake.common.errors import CdprError
from cdpr_drake.common.files import (
    check_output_file,
    claim_output_folder,
    finite_or_none,
    release_folders,
    write_error,
)
from cdpr_drake.common.hosts import listen_host
from cdpr_drake.common.input_checks import parse_integer, parse_number, short
from cdpr_drake.common.progress import ProgressBar
from cdpr_drake.jobs import build as build_job
from cdpr_drake.jobs.calibrate import CalibrationJob, calibrate_job
from cdpr_drake.jobs.demo import demo_job
from cdpr_drake.jobs.export import export_job
from cdpr_drake.jobs.info import robot_summary
from cdpr_drake.jobs.simulate import (
    DEFAULT_ROBOT,
    LcmResult,
    default_move_note,
    lcm_summary,
    load_settings,
    parse_faults,
    plan_motion,
    scenario_job,
    scenario_robot,
    simulate_job,
    simulation_summary,
)
from cdpr_drake.jobs.teleop import teleop_job
from cdpr_drake.jobs.trajectory import plan_waypoints, trajectory_job
from cdpr_drake.jobs.tune import tune_job, tune_summary
from cdpr_drake.jobs.workspace import empty_workspace_reason, workspace_job, workspace_summary
from cdpr_drake.model.presets import PRESETS
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.trajectories import sample_times
from cdpr_drake.planning.waypoints import load_waypoints
from cdpr_drake.settings.controllers import controller_names
from cdpr_drake.settings.scenario import load_scenario
from cdpr_drake.views.meshcat_scene import serve_until_interrupted

_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {}
CONTROLLER_HELP = (
    f"the cable controller: {', '.join(controller_names())}, or package.module:NAME naming a ControllerVariant "
    "of your own (default: the settings')"
)


def _command(name: str):
    def register(fn: Callable[[argparse.Namespace], int]):
        _COMMANDS[name] = fn
        return fn

    return register


def _robot(args: argparse.Namespace) -> CableRobot:
    return CableRobot.load(args.robot or DEFAULT_ROBOT)


def _exit_status(interrupted: bool, violated: bool, allowed: bool) -> int:
    """128 + signal when interrupted; 1 when the result broke the robot's limits (unless allowed); else 0."""
    if interrupted:
        return interrupts.exit_code()
    if violated and not allowed:
        print("exit status 1: the result breaks the robot's limits (--allow-violations accepts it)", file=sys.stderr)
        return 1
    return 0


@_command("info")
def _info(args: argparse.Namespace) -> int:
    print(robot_summary(_robot(args)))
    return 0


@_command("simulate")
def _simulate(args: argparse.Namespace) -> int:
    claim_output_folder(args.out)
    listen_host(args.host)  # Meshcat listens there, drawing live or only recording
    if args.scenario is not None:
        return _simulate_scenario(args)
    robot, traj, space = plan_motion(args.robot, args.waypoints, args.mode, args.space)  # its robot: given, the file's
    if args.waypoints is None:
        print(default_move_note(robot, traj), flush=True)
    config = load_settings(args.config, robot.name, args.controller)
    if args.no_feedforward:
        config = config.replace(feedforward=False)
    faults = parse_faults(args.fault, robot) if args.fault else None
    return _run_simulation(
        args, robot, lambda **kw: simulate_job(robot, traj, space, config, args.out, faults=faults, **kw)
    )


def _run_simulation(args: argparse.Namespace, robot: CableRobot, job) -> int:
    """Runs ``job(live=, progress=, announce=, allow_violations=)`` under a progress bar; prints its summary."""
    bar = ProgressBar(f"simulate {robot.name}")
    try:
        result = job(
            live=args.meshcat,
            progress=bar,
            announce=lambda text: print(text, flush=True),
            allow_violations=args.allow_violations,
            meshcat_host=args.host,
            long=args.long,
        )
    finally:
        bar.close()
    m = result.metrics
    if isinstance(result, LcmResult):
        print(lcm_summary(m, robot, args.out), flush=True)
        return _exit_status(False, bool(m["violations"]), args.allow_violations)
    print(simulation_summary(m, robot, result.folder or args.out), flush=True)
    if args.meshcat and not m["interrupted"]:
        serve_until_interrupted(result.meshcat)
        return interrupts.exit_code()  # serving ends only by a signal: 128 + N, as any command it stops
    return _exit_status(m["interrupted"], bool(m["violations"]), args.allow_violations)


def _simulate_scenario(args: argparse.Namespace) -> int:
    """``simulate --scenario FILE``: the file names the robot, plan, settings, faults, controller, hardware."""
    flags = {"--waypoints": args.waypoints, "--mode": args.mode, "--space": args.space, "--config": args.config,
             "--fault": args.fault, "--no-feedforward": args.no_feedforward,
             "--controller": args.controller, "--robot": args.robot}  # fmt: skip
    given = [flag for flag, value in flags.items() if value]
    if given:
        raise CdprError(f"--scenario names the plan and settings itself; drop {', '.join(given)}")
    scenario = load_scenario(args.scenario)
    return _run_simulation(args, scenario_robot(scenario), lambda **kw: scenario_job(scenario, args.out, **kw))


@_command("tune")
def _tune(args: argparse.Namespace) -> int:
    check_output_file(args.out)
    robot, traj, space = plan_motion(args.robot, args.waypoints, None, None)
    config = load_settings(args.config, robot.name, args.controller)
    result = tune_job(robot, traj, space, config, args.out)
    print(tune_summary(result, robot, args.out), flush=True)
    return 0


@_command("teleop")
def _teleop(args: argparse.Namespace) -> int:
    listen_host(args.host)
    robot = _robot(args)
    outcome = teleop_job(robot, args.host, args.duration, announce=lambda text: print(text, flush=True))
    print(
        f"teleop ended after {outcome.sim_seconds:.1f} s simulated ({outcome.wall_seconds:.1f} s wall); "
        f"{outcome.refused} target(s) refused as infeasible"
    )
    return 0


@_command("export")
def _export(args: argparse.Namespace) -> int:
    print(export_job(_robot(args), args.out))
    return 0


def _run_build(
    robot: CableRobot,
    plan_file: str | None,
    layers: int | None,
    config,
    out: str,
    long: bool = False,
    build: dict | None = None,
) -> dict:
    """The build job under a progress bar; prints its summary."""
    bar = ProgressBar(f"build {robot.name}")
    try:
        report = build_job.build_command(
            robot, plan_file, layers, config, out, long=long, announce=_announce, progress=bar, build=build
        )
    finally:
        bar.close()
    print(build_job.summary(report, report.get("results_folder") or out))
    return report


def _announce(text: str) -> None:
    print(text, flush=True)


CONFIG_HELP = "simulation settings YAML, laid over the robot's shipped settings (SimulationConfig's keys and groups)"

BUILD_FLAGS = {
    "tool_length": ("the tool from the platform's bottom to the gripper's jaws", "m"),
    "speed": ("the peak speed of a move", "m/s"),
    "acceleration": ("the peak acceleration of a move", "m/s^2"),
    "settle_time": ("the wait at the target before releasing", "s"),
    "tension_margin": ("the timing's tension margin: tensions planned within f_min + it .. f_max - it", "N"),
}
"""The build settings ``cdpr-drake build`` takes as flags (``--tool-length``, ...), over the plan's ``build:``
section (:mod:`cdpr_drake.construction.build_settings` has them all)."""


@_command("build")
def _build(args: argparse.Namespace) -> int:
    if args.plan is not None and not args.plan.strip():
        raise CdprError("--plan: an empty path (leave --plan out to build the default house)")
    robot = _robot(args)
    config = load_settings(args.config, robot.name, build=True) if args.config else None
    flags = {name: getattr(args, name) for name in BUILD_FLAGS if getattr(args, name) is not None}
    report = _run_build(robot, args.plan, args.layers, config, args.out, args.long, flags)
    missed = [name for name, ok in report["targets"].items() if not ok]
    if missed and not report["interrupted"]:
        print(f"targets missed: {', '.join(missed)}", file=sys.stderr)
    return _exit_status(report["interrupted"], bool(missed), args.allow_violations)


@_command("demo")
def _demo(args: argparse.Namespace) -> int:
    bar = ProgressBar("demo")
    try:
        report = demo_job(_robot(args), args.out, announce=_announce, progress=bar)
    finally:
        bar.close()
    print(build_job.summary(report, report.get("results_folder") or args.out))
    missed = [name for name, ok in report["targets"].items() if not ok]
    return _exit_status(report["interrupted"], bool(missed), False)


def _floats(text: str, count: int, what: str) -> np.ndarray:
    """``count`` comma-separated finite numbers in ASCII digits (float() also reads full-width and Arabic-Indic
    digits and 1_0, which no other loader here takes)."""
    values = [parse_number(v) for v in text.split(",")]
    if len(values) != count or any(v is None for v in values):
        raise CdprError(f"{what}: expected {count} comma-separated finite numbers in ASCII digits, got {short(text)}")
    return np.array(values, dtype=float)


@_command("workspace")
def _workspace(args: argparse.Namespace) -> int:
    claim_output_folder(args.out)
    robot = _robot(args)
    orientations = np.deg2rad(np.array([_floats(o, 3, "--orientation") for o in args.orientation or ["0,0,0"]]))
    bar = ProgressBar(f"workspace {robot.name}")
    try:
        summary, result = workspace_job(
            robot, args.out, orientations, args.resolution, args.force, args.torque, progress=bar
        )
    finally:
        bar.close()
    print(workspace_summary(summary, result, robot, args.resolution, args.out))
    if not result.mask.any():
        reason = empty_workspace_reason(robot, orientations, args.force, args.torque, summary["fraction_per_criterion"])
        print(f"warning: {reason}", file=sys.stderr)
    return 0


@_command("trajectory")
def _trajectory(args: argparse.Namespace) -> int:
    claim_output_folder(args.out)
    plan = load_waypoints(args.waypoints)
    robot = CableRobot.load(args.robot or plan.robot or DEFAULT_ROBOT)
    motion = plan_waypoints(
        robot, plan, mode=args.mode, space=args.space, time_optimal=args.time_optimal,
        v_max=args.v_max, a_max=args.a_max, tension_margin=args.tension_margin,
    )  # fmt: skip
    traj, limits = motion.trajectory, motion.limits
    if limits is not None:
        print(f"timed optimally within {limits.winch_speed:g} m/s, {limits.winch_acceleration:g} m/s^2 and a "
              f"{limits.tension_margin:g} N tension margin: {traj.end_time() - traj.start_time():.3f} s")  # fmt: skip
    points = np.array([w.pose[:3] for w in plan.waypoints], dtype=float)
    report = trajectory_job(robot, traj, motion.space, args.out, args.rate, motion.v_max, motion.a_max, points)
    print(report.summary())
    rows = sample_times(traj, args.rate).size  # the check ran at the rate or CHECK_RATE_HZ, the CSV at the rate
    print(
        f"wrote {args.out}/cable_trajectory.csv ({rows} rows at {args.rate:g} Hz), "
        "trajectory_check.json, cable_lengths.png, platform_xyz.png"
    )
    return _exit_status(False, not report.ok, args.allow_violations)


@_command("calibrate")
def _calibrate(args: argparse.Namespace) -> int:
    claim_output_folder(args.out)
    job = CalibrationJob(
        args.lasers,
        args.data,
        args.poses,
        args.seed,
        args.anchor_error,
        args.noise,
        args.reading_noise,
        args.length_noise,
        args.encoder_noise,
    )
    nominal = _robot(args)
    bar = ProgressBar(f"calibrate {nominal.name}")
    try:
        outcome = calibrate_job(nominal, job, args.out, progress=bar)
    finally:
        bar.close()
    print("\n".join(outcome.lines))
    return 0 if outcome.fit_ok else 1


@_command("sweep")
def _sweep(args: argparse.Namespace) -> int:
    if args.run is None:  # the arguments first: a bad one is refused before Dask is imported (1.1 s)
        if args.workers is not None:
            if args.scheduler:
                raise CdprError("--workers sizes the local cluster; with --scheduler the workers are the cluster's")
            if not 1 <= args.workers <= 1024:
                raise CdprError(f"--workers: expected 1 .. 1024, got {args.workers}")
        if not 0 <= args.dashboard_port <= 65535:
            raise CdprError(f"--dashboard-port: expected 0 .. 65535, got {args.dashboard_port}")
        if args.scheduler is not None and not args.scheduler.strip():
            raise CdprError("--scheduler: an empty address (expected tcp://host:8786)")
        if not args.scheduler:
            listen_host(args.host)  # the local cluster's scheduler, workers and dashboard listen there
    # Dask and pyarrow are loaded when a sweep runs: importing them here costs every other command 1.1 s
    # (cdpr-drake info: 2.9 s -> 4.0 s, measured).
    sweep_job = importlib.import_module("cdpr_drake.jobs.sweep")
    spec = sweep_job.load_spec(args.spec)
    if args.run is not None:
        row = sweep_job.run_alone(spec, args.run)
        print(json.dumps(finite_or_none(row), indent=2))
        return 0 if not row["error"] else 1
    claim_output_folder(args.out)
    where = (
        f"the Dask scheduler at {args.scheduler}"
        if args.scheduler
        else "this process (serial)"
        if args.workers == 1
        else f"a local Dask cluster of {args.workers or 'one worker per core'}"
    )
    robots = dict(spec.grid).get("robot")
    of = f"{len(robots)} robots" if robots else os.path.basename(spec.robot)
    print(
        f"sweep '{spec.name}': {spec.total_runs} {spec.job} runs of {of} on {where} (Ctrl-C keeps what finished)",
        flush=True,
    )
    bar = ProgressBar(f"sweep {spec.name}")
    try:
        result = sweep_job.sweep_job(
            spec,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=bar,
            announce=lambda text: print(text, flush=True),
            host=args.host,
            dashboard_port=args.dashboard_port,
            quiet=True,
        )
    finally:
        bar.close()
    print(sweep_job.sweep_report(result), flush=True)
    outcome = result.outcome
    if outcome.interrupted:
        return interrupts.exit_code()
    if outcome.table.num_rows and outcome.errors == outcome.table.num_rows:
        print("exit status 1: every run failed (see the error column)", file=sys.stderr)
        return 1
    return 0 if outcome.complete else 1


# ----------------------------------------------------------------------- main
def _number_argument(text: str) -> float:
    """A finite number written in ASCII digits (float() alone takes "１２", "nan", "inf" and "1e400")."""
    value = parse_number(text)
    if value is None:
        raise argparse.ArgumentTypeError(f"expected a finite number in ASCII digits, got {short(text)}")
    return value


def _integer_argument(text: str) -> int:
    """A whole number of at most 15 ASCII digits (int() alone takes "１２" and "٣")."""
    value = parse_integer(text)
    if value is None:
        raise argparse.ArgumentTypeError(f"expected a whole number in ASCII digits, got {short(text)}")
    return value


WAYPOINT_COMMANDS = ("simulate", "trajectory", "tune")
"""The commands that read a waypoint file, whose robot is theirs unless --robot names one."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cdpr-drake",
        description="Cable-driven parallel robots in Drake.",
        epilog="Example: cdpr-drake info --robot seed",
    )
    parser.add_argument("--verbose", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, help_text: str, example: str) -> argparse.ArgumentParser:
        p = sub.add_parser(
            name,
            help=help_text,
            description=help_text,
            epilog=textwrap.dedent(f"Example:\n  {example}"),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        default = f"a waypoint file's robot, else {DEFAULT_ROBOT}" if name in WAYPOINT_COMMANDS else DEFAULT_ROBOT
        p.add_argument("--robot", help=f"a preset ({', '.join(PRESETS)}) or a robot YAML file (default: {default})")
        # SUPPRESS: without it the subcommand's default would undo "cdpr-drake --verbose CMD".
        p.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS, help="show tracebacks of errors")
        return p

    add(
        "info",
        "Print a robot's anchors, limits and Jacobian conditioning at home.",
        "cdpr-drake info --robot seed_crossed",
    )
    ws = add(
        "workspace",
        "Compute the wrench-feasible workspace; write plots and a JSON summary.",
        "cdpr-drake workspace --robot seed_crossed --orientation 0,0,5 --out results/ws",
    )
    ws.add_argument(
        "--orientation",
        action="append",
        metavar="R,P,Y",
        help="roll,pitch,yaw in degrees; repeat for an orientation set (default 0,0,0)",
    )
    ws.add_argument("--resolution", type=_integer_argument, default=40, help="grid cells per axis (default 40)")
    ws.add_argument("--force", type=_number_argument, default=0.0, help="extra force box half-width, N (default 0)")
    ws.add_argument("--torque", type=_number_argument, default=0.0, help="extra torque box half-width, N m (default 0)")
    ws.add_argument("--out", default="results/workspace", help="output folder")
    tr = add(
        "trajectory",
        "Plan a trajectory through waypoints, check it, write CSV and plots.",
        "cdpr-drake trajectory --waypoints examples/waypoints_tour.yaml --space task --out results/tour",
    )
    tr.add_argument("--waypoints", required=True, help="waypoint YAML file (see examples/)")
    tr.add_argument("--mode", choices=["stop", "through"], help="override every waypoint's mode")
    tr.add_argument("--space", choices=["cable", "task"], help="override the file's space")
    tr.add_argument("--rate", type=_number_argument, default=100.0, help="CSV sample rate, Hz (default 100)")
    tr.add_argument("--v-max", type=_number_argument, default=None, help="winch cable speed limit, m/s")
    tr.add_argument("--a-max", type=_number_argument, default=None, help="winch cable acceleration limit, m/s^2")
    tr.add_argument(
        "--time-optimal",
        action="store_true",
        help="replace the waypoints' times by the fastest timing within --v-max, --a-max and the tension margin "
        "(a task-space path; the file's limits: fill in what the flags leave out)",
    )
    tr.add_argument(
        "--tension-margin", type=_number_argument, default=None, help="with --time-optimal: tension margin, N"
    )
    tr.add_argument(
        "--allow-violations", action="store_true", help="exit 0 even when the check finds a violation (default: 1)"
    )
    tr.add_argument("--out", default="results/trajectory", help="output folder")
    sim = add(
        "simulate",
        "Simulate the robot in Drake following waypoints (default: the point-to-point move).",
        "cdpr-drake simulate --waypoints examples/waypoints_paper.yaml --meshcat --out results/paper",
    )
    sim.add_argument("--waypoints", help="waypoint YAML file (default: the built-in point-to-point move)")
    sim.add_argument(
        "--scenario",
        help="a scenario YAML naming the robot, plan, settings, faults, controller and hardware in one file "
        "(examples/scenario_*.yaml; instead of --waypoints, --config and --fault)",
    )
    sim.add_argument("--mode", choices=["stop", "through"], help="override every waypoint's mode")
    sim.add_argument("--space", choices=["cable", "task"], help="override the file's space")
    sim.add_argument("--config", help=CONFIG_HELP)
    sim.add_argument("--controller", help=CONTROLLER_HELP)
    sim.add_argument("--no-feedforward", action="store_true", help="PID only, no tension feed-forward")
    sim.add_argument(
        "--fault",
        action="append",
        metavar="KIND:CABLE:TIME[:VALUE]",
        help="inject a fault (cable_break, winch_saturation N m, encoder_slip rad, encoder_noise rad); "
        "repeatable, e.g. --fault cable_break:top_pp:1.5",
    )
    sim.add_argument(
        "--allow-violations",
        action="store_true",
        help="simulate a plan the pre-run check rejects, and exit 0 even when the run breaks a limit; default: "
        "refuse such a plan (exit 2) and exit 1 when the run breaks one of the limits a run must hold: no slack "
        "cable, tension <= f_max, position error <= the tracking tolerance (tracking_tolerance, default 1e-3 of "
        "the frame's diagonal). A dip below f_min with every cable taut is noted, not a failure (the summary "
        "prints the rule with its numbers)",
    )
    sim.add_argument(
        "--meshcat", action="store_true", help="print the Meshcat URL and keep serving after the run until Ctrl-C"
    )
    sim.add_argument(
        "--long", action="store_true", help="run even when the run is expected to take over an hour (default: refuse)"
    )
    sim.add_argument(
        "--host",
        default="localhost",
        help="the address Meshcat listens on (default localhost: this machine only; 0.0.0.0 opens it to the network)",
    )
    sim.add_argument("--out", default="results/simulate", help="output folder")
    tune = add(
        "tune",
        "Design the cable controller's gains and cable step from the robot's model; write a settings file.",
        "cdpr-drake tune --robot my_robot.yaml --controller pid --out settings.yaml",
    )
    tune.add_argument(
        "--waypoints", help="waypoint YAML file whose poses the loop is checked at (default: the default move)"
    )
    tune.add_argument("--controller", help=CONTROLLER_HELP)
    tune.add_argument("--config", help="simulation settings YAML whose other fields are kept")
    tune.add_argument("--out", default="settings.yaml", help="the settings file to write (default settings.yaml)")
    cal = add(
        "calibrate",
        "Calibrate the frame anchors from laser-to-plane distances, or (--lasers none) from the redundant cable "
        "lengths alone (real CSV or simulated).",
        "cdpr-drake calibrate --simulate --lasers three --noise 5e-5 --out results/calibration",
    )
    source = cal.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--data",
        help="CSV: a header, then per pose n encoder lengths and k distances (m), optionally the commanded "
        "pose x, y, z (m), roll, pitch, yaw (deg)",
    )
    source.add_argument("--simulate", action="store_true", help="simulate a true robot with anchor errors")
    cal.add_argument(
        "--lasers",
        choices=["one", "three", "none"],
        default="three",
        help="laser rig (default three); none: self-calibration of the anchors and encoder offsets (n > 6)",
    )
    cal.add_argument("--poses", type=_integer_argument, default=60, help="simulated poses (default 60)")
    cal.add_argument(
        "--anchor-error", type=_number_argument, default=5e-3, help="simulated anchor error std, m (default 5e-3)"
    )
    cal.add_argument("--noise", type=_number_argument, default=5e-5, help="simulated laser noise std, m (default 5e-5)")
    cal.add_argument(
        "--reading-noise", type=_number_argument, default=1e-4, help="the lasers' noise std the fit assumes, m (1e-4)"
    )
    cal.add_argument(
        "--length-noise", type=_number_argument, default=1e-5, help="the encoders' noise std the fit assumes, m (1e-5)"
    )
    cal.add_argument(
        "--encoder-noise",
        type=_number_argument,
        default=0.0,
        help="simulated encoders' cable-length noise std, m (default 0: exact encoders)",
    )
    cal.add_argument("--seed", type=_integer_argument, default=0, help="random seed of the simulation")
    cal.add_argument("--out", default="results/calibration", help="output folder")
    tel = add(
        "teleop",
        "Drive the simulated robot with Meshcat pose sliders, live, in real time.",
        "cdpr-drake teleop --robot seed",
    )
    tel.add_argument(
        "--duration", type=_number_argument, default=0.0, help="stop after this many seconds (0: until stopped)"
    )
    tel.add_argument(
        "--host",
        default="localhost",
        help="the address Meshcat listens on (default localhost: this machine only; 0.0.0.0 opens it to the network)",
    )
    exp = add(
        "export",
        "Write the robot (frame, platform, spools) as an SDFormat file for Drake's Parser.",
        "cdpr-drake export --robot seed --out seed.sdf",
    )
    exp.add_argument("--out", required=True, help="the .sdf file to write")
    bld = add(
        "build",
        "Lay a building plan's bricks and mortar in simulation: plan, check, simulate, report.",
        "cdpr-drake build --plan examples/plan_house.yaml --layers 2 --out results/build",
    )
    bld.add_argument("--plan", help="building plan YAML (default: examples/plan_house.yaml, a small house)")
    bld.add_argument(
        "--layers", type=_integer_argument, default=None, help="number of layers (default: the plan's, else 2)"
    )
    bld.add_argument("--config", help=CONFIG_HELP)
    for name, (what, unit) in BUILD_FLAGS.items():
        bld.add_argument(
            f"--{name.replace('_', '-')}",
            type=_number_argument,
            default=None,
            help=f"{what}, {unit} (default: the plan's build: section, else by brick size)",
        )
    bld.add_argument(
        "--allow-violations",
        action="store_true",
        help="exit 0 even when a target (1 mm, 1 deg, no slack, tensions within limits) is missed (default: 1)",
    )
    bld.add_argument(
        "--long", action="store_true", help="run even when the simulation is expected to take over an hour"
    )
    bld.add_argument("--out", default="results/build", help="output folder")
    swp = sub.add_parser(
        "sweep",
        help="Run a sweep or Monte Carlo study (a spec file) serially or on a Dask cluster.",
        description="Run a sweep or Monte Carlo study (a spec file) serially or on a Dask cluster; write "
        "results.parquet (as the runs arrive; the same command resumes), summary.json and plots.",
        epilog=textwrap.dedent(
            """\
            Examples:
              cdpr-drake sweep examples/sweep_tracking.yaml --out results/tracking
              cdpr-drake sweep examples/sweep_tracking.yaml --out results/tracking --scheduler tcp://host:8786
              cdpr-drake sweep examples/sweep_tracking.yaml --run 17   (one run alone, its row printed)"""
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    swp.add_argument("spec", help="the sweep's spec YAML (see examples/sweep_*.yaml, docs/experiments.md)")
    swp.add_argument("--out", default="results/sweep", help="output folder (default results/sweep)")
    swp.add_argument(
        "--scheduler", help="a running Dask scheduler's address, tcp://host:8786 (default: a local cluster)"
    )
    swp.add_argument(
        "--host",
        default="127.0.0.1",
        help="the address the local cluster's scheduler, workers and dashboard listen on (default 127.0.0.1: this "
        "machine only; 0.0.0.0 opens them to the network)",
    )
    swp.add_argument(
        "--dashboard-port",
        type=_integer_argument,
        default=0,
        help="the local cluster's dashboard port (default 0: a free one, announced; Dask's usual is 8787)",
    )
    swp.add_argument(
        "--workers", type=_integer_argument, help="local cluster size (default: one per core; 1: serial, no Dask)"
    )
    swp.add_argument(
        "--run", type=_integer_argument, help="run only this run_id, here, and print its row (nothing written)"
    )
    swp.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS, help="show tracebacks of errors")
    demo = add(
        "demo",
        "Run the main job on the built-in defaults: build the default house plan.",
        "cdpr-drake demo --out results/demo",
    )
    demo.add_argument("--out", default="results/demo", help="output folder")
    return parser


_MACHINE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM})
"""OSErrors that are the machine's, not the project's: one error line (exit 2), not an internal error."""


def _unexpected(e: BaseException, verbose: bool) -> int:
    """An exception no layer turned into a CdprError: the machine's (exit 2) or a bug (exit 3), one line."""
    if verbose:
        traceback.print_exception(e)
    if isinstance(e, OSError) and e.errno in _MACHINE_ERRNOS:  # the machine's: a full disk, a read-only folder
        print(f"error: {write_error(str(e.filename or '(a file)'), e)}", file=sys.stderr)
        return 2
    print(
        f"error: internal error ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
        "this is a bug, please report it with the output of --verbose",
        file=sys.stderr,
    )
    return 3


def main(argv: Sequence[str] | None = None, restore_signals: bool = True) -> int:
    """Entry point of the ``cdpr-drake`` console script.

    Exit status: 0 done; 1 the result breaks the robot's limits or misses its
    targets (see ``--allow-violations``), or a calibration found no fit; 2 bad
    input (one ``error:`` line); 3 an internal error (a bug: ``--verbose``
    shows its traceback); 128 + N after signal N (130 Ctrl-C, 143 SIGTERM,
    129 SIGHUP): a signal that stops the work leaves what was computed so far written and marked
    interrupted; one that comes once the work is done (while the set is written) leaves the set whole
    and marked as it is, and the status still says the signal came.
    ``restore_signals``: put back the signal handlers found on entry when done
    (the console script keeps its own until the process ends).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    for arg in argv:  # argparse gives "--x=--" as an empty list, past the option's own type check
        if arg.startswith("--") and arg.endswith("=--"):
            print(f"error: {arg[:-3]}: expected a value, got '--'", file=sys.stderr)
            return 2
    args = _parser().parse_args(argv)
    verbose = getattr(args, "verbose", False)
    previous = {s: signal.getsignal(s) for s in interrupts.SIGNALS}
    interrupts.install()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            status = _COMMANDS[args.command](args)
        for message in dict.fromkeys(str(w.message).splitlines()[0] for w in caught if str(w.message)):
            print(f"warning: {message}", file=sys.stderr)
        return status
    except CdprError as e:
        if verbose:
            traceback.print_exc()
        print(f"error: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, SystemExit, Exception) as e:  # SystemExit: a library's exit inside a command
        if not interrupts.caused(e):
            return _unexpected(e, verbose)
        interrupts.note_keyboard_interrupt()
        name = signal.Signals(interrupts.received() or signal.SIGINT).name
        print(f"error: interrupted ({name}) before a complete set of results was written", file=sys.stderr)
        return interrupts.exit_code()
    finally:
        release_folders()  # the --out folders this command locked
        if restore_signals and threading.current_thread() is threading.main_thread():
            for s, handler in previous.items():
                signal.signal(s, handler)
        if restore_signals:  # in a Python session: a later error elsewhere is not taken for this signal's
            interrupts.forget()


if __name__ == "__main__":
    sys.exit(main())
