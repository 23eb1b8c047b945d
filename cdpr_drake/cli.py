"""The ``cdpr-drake`` command: parses arguments and calls the package.

Errors a user can cause are printed as one line starting with ``error:``
(exit status 2); ``--verbose`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Callable, Sequence

import numpy as np

from cdpr_drake.errors import CdprError
from cdpr_drake.io_utils import check_output_file, check_output_folder
from cdpr_drake.robot import CableRobot
from cdpr_drake.validation import short

_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {}


def _command(name: str):
    def register(fn: Callable[[argparse.Namespace], int]):
        _COMMANDS[name] = fn
        return fn

    return register


def _robot(args: argparse.Namespace) -> CableRobot:
    return CableRobot.load(args.robot)


# ----------------------------------------------------------------------- info
def robot_summary(robot: CableRobot) -> str:
    """A one-screen text summary: anchors, limits and the Jacobian at home."""
    from cdpr_drake.kinematics import inverse_kinematics, jacobian

    home = robot.home_pose
    lengths = inverse_kinematics(robot, home)
    J = jacobian(robot, home)
    sv = np.linalg.svd(J, compute_uv=False)
    redundancy = (
        f"redundancy {robot.redundancy}" if robot.redundancy else "not redundant (n = 6: tensions cannot be adjusted)"
    )
    lines = [
        f"robot '{robot.name}': {robot.n_cables} cables, {redundancy}",
        f"platform mass {robot.mass:g} kg; home pose xyz {np.round(home[:3], 4).tolist()} m, "
        f"rpy {np.round(np.rad2deg(home[3:]), 3).tolist()} deg",
        "",
        f"{'cable':<12}{'U_i in W (m)':>30}{'S_i in P (m)':>30}{'l_i home':>10}"
        f"{'f_min':>8}{'f_max':>8}{'pulley r':>10}",
    ]
    for i in range(robot.n_cables):
        U = " ".join(f"{v:9.4f}" for v in robot.frame_anchors[i])
        S = " ".join(f"{v:9.4f}" for v in robot.platform_anchors[i])
        lines.append(
            f"{robot.cable_names[i]:<12}{U:>30}{S:>30}{lengths[i]:10.4f}"
            f"{robot.f_min[i]:8.2f}{robot.f_max[i]:8.2f}{robot.pulley_radii[i]:10.4f}"
        )
    lines += [
        "",
        f"cable length limits {robot.length_min.min():g} .. {robot.length_max.max():g} m",
        "Jacobian J at home (l_dot = J [v; w]):",
        "  singular values " + " ".join(f"{s:.4g}" for s in sv),
        f"  condition number {sv[0] / sv[-1]:.4g}",
    ]
    return "\n".join(lines)


@_command("info")
def _info(args: argparse.Namespace) -> int:
    print(robot_summary(_robot(args)))
    return 0


# ------------------------------------------------------------------- simulate
def _load_config(path: str | None):
    from cdpr_drake.sim_config import SimulationConfig, load_config

    return SimulationConfig() if path is None else load_config(path)


def run_simulation(robot: CableRobot, traj, space: str, config, out: str, live: bool = False, faults=None) -> dict:
    """Simulates, then writes the plots, diagram.dot, recording.html and (last) metrics.json into ``out``.

    ``metrics.json`` is written last and an older one removed first: a folder
    holding one holds the whole set. Its ``interrupted`` is true when the run was
    stopped early or a signal came while the files were written; ``violations``
    lists the robot's limits the run broke. ``live`` prints the Meshcat URL
    before the run (the scene is served while it runs).
    """
    import os

    from cdpr_drake import interrupts, plotting
    from cdpr_drake.diagrams import build_diagram, run
    from cdpr_drake.diagrams.simulation import limit_violations
    from cdpr_drake.io_utils import write_json_atomic, write_text_atomic
    from cdpr_drake.progress import ProgressBar
    from cdpr_drake.systems.visualization import make_meshcat

    meshcat = make_meshcat("localhost")
    station = build_diagram(robot, traj, config, space=space, meshcat=meshcat, record=True, live=live, faults=faults)
    if live:
        print(f"Meshcat: open {meshcat.web_url()} in a browser (simulating now)", flush=True)
    bar = ProgressBar(f"simulate {robot.name}")
    try:
        log = run(station, progress=bar)
    finally:
        bar.close()
    with interrupts.deferred():
        metrics_path = os.path.join(out, "metrics.json")
        if os.path.exists(metrics_path):
            os.remove(metrics_path)
        write_text_atomic(os.path.join(out, "diagram.dot"), log.graphviz)
        write_text_atomic(os.path.join(out, "recording.html"), meshcat.StaticHtml())
        plotting.simulation_figures(log, robot, out)
        m = dict(log.metrics)
        m["violations"] = limit_violations(m["slack_events"], m["max_tension_n"], robot)
        m["interrupted"] = bool(log.interrupted or interrupts.received() is not None)
        write_json_atomic(metrics_path, m)
    state = "INTERRUPTED: the files hold the run up to the interruption\n" if m["interrupted"] else ""
    verdict = f"  LIMITS VIOLATED: {'; '.join(m['violations'])}\n" if m["violations"] else ""
    if not m["slack_events"] and m["min_tension_n"] < float(robot.f_min.min()):
        verdict += (
            f"  note: the lowest tension, {m['min_tension_n']:.2f} N, dipped below the planning minimum f_min "
            f"{robot.f_min.min():g} N (the cables stayed taut)\n"
        )
    mm = 1e3
    print(
        f"{state}simulated {m['sim_seconds']:.2f} s of '{robot.name}' ({m['space']} space) "
        f"in {m['wall_seconds']:.1f} s (real-time factor {m['realtime_factor']:.1f} with drawing and recording, "
        f"{m['integrator']} at {m['time_step_s'] * mm:g} ms)\n{verdict}"
        f"  position error: RMS {m['rms_position_error_m'] * mm:.3f} mm, "
        f"max {m['max_position_error_m'] * mm:.3f} mm\n"
        f"  orientation error: RMS {m['rms_orientation_error_rad']:.2e} rad, "
        f"max {m['max_orientation_error_rad']:.2e} rad\n"
        f"  tensions {m['min_tension_n']:.2f} .. {m['max_tension_n']:.2f} N "
        f"(limits {robot.f_min.min():g} .. {robot.f_max.max():g} N), slack events {m['slack_events']}\n"
        f"  wrote {out}/metrics.json, recording.html, fig10_cable_lengths.png, fig11_xyz_predicted_actual.png, "
        "tensions.png, tracking_error.png, diagram.dot"
    )
    for fault in m.get("faults_injected", []):
        delay = fault["detection_delay_s"]
        seen = f"detected after {delay * 1e3:.0f} ms" if fault["detected"] else "NOT detected"
        print(f"  fault {fault['kind']} on {fault['cable']} at {fault['time_s']:g} s: {seen}")
    if "supervisor_stopped_at_s" in m:
        stop = m["supervisor_stopped_at_s"]
        stopped = f"stopped (holding) at {stop:.3f} s" if stop is not None else "no stop"
        print(f"  supervisor: {stopped}; final speed {m['final_state']['speed_mps'] * 1e3:.2f} mm/s")
    if live and not m["interrupted"]:
        _serve(meshcat)
    return m


def _serve(meshcat) -> None:
    """Keeps the Meshcat server up until Ctrl-C (or SIGTERM, SIGHUP), terminal or not."""
    import time

    print(f"Meshcat is serving the scene at {meshcat.web_url()}; press Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass


@_command("simulate")
def _simulate(args: argparse.Namespace) -> int:
    from cdpr_drake.trajectory import default_trajectory
    from cdpr_drake.waypoints import build_trajectory, load_waypoints

    check_output_folder(args.out)
    config = _load_config(args.config)
    if args.waypoints:
        plan = load_waypoints(args.waypoints)
        robot = CableRobot.load(args.robot if args.robot != "seed" or plan.robot is None else plan.robot)
        traj, space = build_trajectory(robot, plan, mode=args.mode, space=args.space)
    else:
        robot = _robot(args)
        traj, space = default_trajectory(robot), "task"
    if args.no_feedforward:
        config = config.replace(feedforward=False)
    faults = None
    if args.fault:
        faults = _parse_faults(args.fault, robot)
        faults.check(robot.n_cables, t_end=traj.end_time() + 0.5)
    m = run_simulation(robot, traj, space, config, args.out, live=args.meshcat, faults=faults)
    return _exit_status(m["interrupted"], bool(m["violations"]), args.allow_violations)


def _exit_status(interrupted: bool, violated: bool, allowed: bool) -> int:
    """128 + signal when interrupted; 1 when the result broke the robot's limits (unless allowed); else 0."""
    from cdpr_drake import interrupts

    if interrupted:
        return interrupts.exit_code()
    if violated and not allowed:
        print("exit status 1: the result breaks the robot's limits (--allow-violations accepts it)", file=sys.stderr)
        return 1
    return 0


def _parse_faults(specs: list[str], robot: CableRobot):
    from cdpr_drake.faults import Fault, FaultSchedule

    faults = []
    for spec in specs:
        parts = spec.split(":")
        if len(parts) not in (3, 4):
            raise CdprError(f"--fault {short(spec)}: expected KIND:CABLE:TIME[:VALUE], e.g. cable_break:top_pp:1.5")
        kind, cable, time_s = parts[:3]
        names = list(robot.cable_names)
        index = names.index(cable) if cable in names else (int(cable) if cable.isdigit() else -1)
        if not 0 <= index < robot.n_cables:
            raise CdprError(f"--fault {short(spec)}: no cable {short(cable)}; the cables are {', '.join(names)}")
        try:
            values = [float(time_s)] + ([float(parts[3])] if len(parts) == 4 else [])
        except ValueError:
            raise CdprError(f"--fault {short(spec)}: TIME and VALUE must be numbers") from None
        try:
            faults.append(Fault(kind, index, *values))
        except CdprError as e:
            raise CdprError(f"--fault {short(spec)}: {e}") from None
    schedule = FaultSchedule(tuple(faults))
    schedule.check(robot.n_cables)
    return schedule


@_command("teleop")
def _teleop(args: argparse.Namespace) -> int:
    import time

    from cdpr_drake.diagrams import build_teleop_diagram, make_simulator
    from cdpr_drake.systems.teleop import refusal_message

    robot = _robot(args)
    if not 0 <= args.duration <= 1e6:
        raise CdprError(f"--duration: expected 0 .. 1e6 s, got {args.duration:g}")
    from cdpr_drake.systems.visualization import make_meshcat

    meshcat = make_meshcat(args.host)
    station = build_teleop_diagram(robot, meshcat)
    simulator = make_simulator(station)
    refusals = station.output_port("teleop_refusals")
    simulator.set_target_realtime_rate(1.0)
    meshcat.AddButton("Stop teleop")
    print(
        f"teleop: open {meshcat.web_url()}; move the sliders (keys Q/E, A/D, S/W, J/L, K/I, U/O); "
        "press 'Stop teleop' or Ctrl-C to end"
    )
    simulator.Initialize()
    t_end = args.duration if args.duration > 0 else float("inf")
    start = time.perf_counter()
    refused = 0
    try:
        while simulator.get_context().get_time() < t_end and meshcat.GetButtonClicks("Stop teleop") == 0:
            simulator.AdvanceTo(simulator.get_context().get_time() + 0.05)
            last = refusals.Eval(simulator.get_context())
            if last[0] > refused:
                refused = int(last[0])
                print(refusal_message(last), flush=True)
    except KeyboardInterrupt:
        pass
    print(
        f"teleop ended after {simulator.get_context().get_time():.1f} s simulated "
        f"({time.perf_counter() - start:.1f} s wall); {refused} target(s) refused as infeasible"
    )
    return 0


@_command("export")
def _export(args: argparse.Namespace) -> int:
    from cdpr_drake.io_utils import write_text_atomic
    from cdpr_drake.sdformat import robot_to_sdformat

    check_output_file(args.out)
    robot = _robot(args)
    write_text_atomic(args.out, robot_to_sdformat(robot))
    print(
        f"wrote {args.out}: frame, platform and {robot.n_cables} spools of '{robot.name}' as SDFormat "
        "(load with pydrake.multibody.parsing.Parser; the cables are cdpr_drake.systems.CableForceSystem)"
    )
    return 0


def _run_build(robot: CableRobot, plan_file: str | None, layers: int | None, config, out: str) -> dict:
    from cdpr_drake import build_job
    from cdpr_drake.construction import load_plan
    from cdpr_drake.construction.plan import MAX_LAYERS
    from cdpr_drake.progress import ProgressBar

    check_output_folder(out)
    if layers is not None and not 1 <= layers <= MAX_LAYERS:
        raise CdprError(f"--layers: expected 1 .. {MAX_LAYERS}, got {layers}")
    plan = load_plan(plan_file or build_job.default_plan_path())
    print(f"planning the build of '{plan.name}' ({plan_file or 'the default plan'}) and checking every move ...")
    planned = build_job.plan_and_check(robot, plan, layers)
    sequence = planned[0]
    bar = ProgressBar(f"build {plan.name}")
    started: list[bool] = []

    def progress(fraction: float, note: str = "") -> None:
        if not started:  # the first report comes once the simulator runs
            started.append(True)
            print(
                f"simulating the build: {len(sequence.bricks)} bricks, {sequence.duration:.1f} s of robot time "
                "(Ctrl-C stops it and keeps what was laid)",
                flush=True,
            )
        bar(fraction, note)

    try:
        report = build_job.run_build(robot, plan, out, layers, config, progress=progress, planned=planned)
    finally:
        bar.close()
    print(build_job.summary(report, out))
    return report


@_command("build")
def _build(args: argparse.Namespace) -> int:
    report = _run_build(
        _robot(args), args.plan, args.layers, _load_config(args.config) if args.config else None, args.out
    )
    missed = [name for name, ok in report["targets"].items() if not ok]
    if missed and not report["interrupted"]:
        print(f"targets missed: {', '.join(missed)}", file=sys.stderr)
    return _exit_status(report["interrupted"], bool(missed), args.allow_violations)


@_command("demo")
def _demo(args: argparse.Namespace) -> int:
    check_output_folder(args.out)
    robot = _robot(args)
    print(robot_summary(robot) + "\n")
    report = _run_build(robot, None, None, None, args.out)
    missed = [name for name, ok in report["targets"].items() if not ok]
    return _exit_status(report["interrupted"], bool(missed), False)


# ------------------------------------------------------------------ workspace
def _floats(text: str, count: int, what: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise CdprError(f"{what}: expected {count} comma-separated numbers, got {short(text)}") from None
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise CdprError(f"{what}: expected {count} comma-separated finite numbers, got {short(text)}")
    return values


@_command("workspace")
def _workspace(args: argparse.Namespace) -> int:
    import os
    import time

    from cdpr_drake import plotting
    from cdpr_drake.io_utils import write_json_atomic
    from cdpr_drake.progress import ProgressBar
    from cdpr_drake.workspace import compute_workspace, wrench_box

    check_output_folder(args.out)
    robot = _robot(args)
    orientations = np.deg2rad(np.array([_floats(o, 3, "--orientation") for o in args.orientation or ["0,0,0"]]))
    if np.any(np.abs(orientations) > 2 * np.pi):
        raise CdprError("--orientation: angles beyond +-360 deg")
    if len(orientations) > 1000:
        raise CdprError(f"--orientation: {len(orientations)} orientations, more than 1000")
    if args.resolution < 2 or args.resolution > 400:
        raise CdprError(f"--resolution: expected 2..400 cells per axis, got {args.resolution}")
    for name in ("force", "torque"):
        value = getattr(args, name)
        if not 0 <= value <= 1e8:
            raise CdprError(f"--{name}: expected a half-width in 0 .. 1e8, got {value:g}")
    bar = ProgressBar(f"workspace {robot.name}")
    t0 = time.perf_counter()
    try:
        result = compute_workspace(
            robot,
            args.resolution,
            orientations=orientations,
            wrench_half_widths=wrench_box(args.force, args.torque),
            progress=bar,
        )
    finally:
        bar.close()
    summary = {"robot": robot.name, **result.summary(), "wall_seconds": time.perf_counter() - t0}
    write_json_atomic(os.path.join(args.out, "workspace.json"), summary)
    plotting.workspace_slices(result, robot, os.path.join(args.out, "workspace_slices.png"))
    plotting.workspace_3d(result, robot, os.path.join(args.out, "workspace_3d.png"))
    from cdpr_drake.io_utils import write_text_atomic
    from cdpr_drake.systems.visualization import frame_the_robot, make_meshcat

    meshcat = make_meshcat("localhost")
    frame_the_robot(meshcat, robot)
    plotting.workspace_meshcat(result, robot, meshcat)
    write_text_atomic(os.path.join(args.out, "workspace.html"), meshcat.StaticHtml())
    fractions = ", ".join(f"{k} {100 * v:.0f}%" for k, v in summary["fraction_per_criterion"].items())
    print(
        f"workspace of '{robot.name}': {result.volume * 1e3:.3f} litres on a {args.resolution}^3 grid "
        f"({result.seconds:.2f} s)\n  grid points passing: {fractions}\n"
        f"  median capacity margin {summary['capacity_margin_median']}, "
        f"median condition number {summary['condition_number_median']}\n  wrote {args.out}/workspace.json, "
        "workspace_slices.png, workspace_3d.png, workspace.html (Meshcat point cloud)"
    )
    if not result.mask.any():
        print(
            f"warning: the workspace is empty: at no grid point can '{robot.name}' hold the platform at "
            f"{'these orientations' if len(orientations) > 1 else 'this orientation'} against the wrench box "
            "(try a smaller angle, --force or --torque)",
            file=sys.stderr,
        )
    return 0


# ----------------------------------------------------------------- trajectory
def write_cable_csv(path: str, robot: CableRobot, t: np.ndarray, lengths: np.ndarray, rates: np.ndarray) -> None:
    """CSV of t, l_i and l_dot_i (SI), the input of a winch controller; written atomically."""
    from cdpr_drake.io_utils import write_text_atomic

    header = ["t_s"] + [f"l_{c}_m" for c in robot.cable_names] + [f"ldot_{c}_mps" for c in robot.cable_names]
    rows = np.c_[t, lengths, rates]
    body = "\n".join(",".join(f"{v:.9g}" for v in row) for row in rows)
    write_text_atomic(path, ",".join(header) + "\n" + body + "\n")


@_command("trajectory")
def _trajectory(args: argparse.Namespace) -> int:
    import dataclasses
    import os

    from cdpr_drake import plotting
    from cdpr_drake.io_utils import write_json_atomic
    from cdpr_drake.trajectory_check import check_trajectory
    from cdpr_drake.waypoints import build_trajectory, load_waypoints

    check_output_folder(args.out)
    for name in ("v_max", "a_max"):
        value = getattr(args, name)
        if value is not None and not 0 < value <= 1e6:
            raise CdprError(f"--{name.replace('_', '-')}: expected a limit in (0, 1e6], got {value:g}")
    plan = load_waypoints(args.waypoints)
    robot = CableRobot.load(args.robot if args.robot != "seed" or plan.robot is None else plan.robot)
    traj, space = build_trajectory(robot, plan, mode=args.mode, space=args.space)
    report = check_trajectory(robot, traj, space, rate_hz=args.rate, v_max=args.v_max, a_max=args.a_max)
    write_cable_csv(os.path.join(args.out, "cable_trajectory.csv"), robot, report.times, report.lengths, report.rates)
    summary = {
        "robot": robot.name,
        "space": space,
        "duration_s": float(traj.end_time() - traj.start_time()),
        "rate_hz": args.rate,
        "ok": report.ok,
        "violations": [dataclasses.asdict(v) for v in report.violations],
        "max_rate_mps": float(np.abs(report.rates).max()),
        "min_tension_n": float(np.nanmin(report.tensions)) if np.isfinite(report.tensions).any() else None,
        "max_tension_n": float(np.nanmax(report.tensions)) if np.isfinite(report.tensions).any() else None,
    }
    write_json_atomic(os.path.join(args.out, "trajectory_check.json"), summary)
    plotting.time_series(
        report.times,
        [(report.lengths, "-", "")],
        "cable length (m)",
        f"{robot.name}: cable lengths ({space} space)",
        os.path.join(args.out, "cable_lengths.png"),
        labels=robot.cable_names,
    )
    plotting.time_series(
        report.times,
        [(report.poses[:, :3], "-", "")],
        "platform position (m)",
        f"{robot.name}: planned platform position",
        os.path.join(args.out, "platform_xyz.png"),
        labels=["x", "y", "z"],
    )
    print(report.summary())
    print(
        f"wrote {args.out}/cable_trajectory.csv ({report.times.size} rows at {args.rate:g} Hz), "
        "trajectory_check.json, cable_lengths.png, platform_xyz.png"
    )
    return _exit_status(False, not report.ok, args.allow_violations)


# ------------------------------------------------------------------ calibrate
@_command("calibrate")
def _calibrate(args: argparse.Namespace) -> int:
    import os

    from cdpr_drake import calibration as cal
    from cdpr_drake.io_utils import write_json_atomic, write_text_atomic
    from cdpr_drake.workspace import sample_poses

    check_output_folder(args.out)
    for name, lo, hi in (("poses", 1, 100_000), ("seed", 0, 2**63 - 1)):
        if not lo <= getattr(args, name) <= hi:
            raise CdprError(f"--{name}: expected {lo} .. {hi}, got {getattr(args, name)}")
    for name in ("anchor_error", "noise"):
        if not 0 <= getattr(args, name) <= 1.0:
            raise CdprError(f"--{name.replace('_', '-')}: expected 0 .. 1 m, got {getattr(args, name):g}")
    nominal = _robot(args)
    lasers = cal.laser_rig(args.lasers, nominal)
    true_robot = None
    if args.data:
        lengths, distances, commanded = cal.read_calibration_csv(args.data, nominal, len(lasers))
    else:
        rng = np.random.default_rng(args.seed)
        errors = rng.normal(0.0, args.anchor_error, nominal.frame_anchors.shape)
        true_robot = nominal.replace(frame_anchors=nominal.frame_anchors + errors)
        commanded = sample_poses(nominal, args.poses, rng, max_angle=np.deg2rad(10))
        # The robot holds poses near those it was sent to: off by the anchor error and 2 deg (sigma).
        held = (
            commanded
            + np.c_[
                rng.normal(0.0, args.anchor_error, (args.poses, 3)), rng.normal(0.0, np.deg2rad(2), (args.poses, 3))
            ]
        )
        lengths, distances = cal.simulate_laser_measurements(true_robot, held, lasers, noise_std=args.noise, rng=rng)
    from cdpr_drake.progress import ProgressBar

    bar = ProgressBar(f"calibrate {nominal.name}")
    try:  # an unidentifiable setup is a CalibrationError: one error line, nothing written
        result = cal.calibrate_laser_plane(nominal, lengths, distances, lasers, initial_poses=commanded, progress=bar)
    finally:
        bar.close()
    robot_path = os.path.join(args.out, "calibrated_robot.yaml")
    if result.fit_ok:
        result.robot.replace(name=f"{nominal.name}_calibrated").to_yaml(robot_path)
    elif os.path.exists(robot_path):
        os.remove(robot_path)  # a robot from an earlier run in this folder is not this run's result
    report = {
        "robot": nominal.name,
        "lasers": args.lasers,
        "poses": int(lengths.shape[0]),
        "residual_rms_before_m": result.residual_rms_before,
        "residual_rms_after_m": result.residual_rms_after,
        "fit_ok": result.fit_ok,
        "identifiability": result.report.summary(),
        "rank": result.report.rank,
        "parameters": result.report.parameters,
        "condition_number": result.report.condition_number,
        "observability_index": result.report.observability_index,
        "estimates_m": result.estimates,
        "std_m": result.std,
    }
    lines = (
        [result.report.summary()]
        + (
            []
            if result.fit_ok
            else [
                f"ERROR: no robot fits these data (readings RMS {result.readings_rms * 1e3:.3f} mm, "
                f"lengths RMS {result.lengths_rms * 1e3:.3f} mm, far above measurement noise): "
                "do not use this fit; no calibrated robot was written"
            ]
        )
        + [f"residual RMS {result.residual_rms_before * 1e3:.4f} mm -> {result.residual_rms_after * 1e3:.4f} mm"]
    )
    if true_robot is not None:
        aligned = cal.align_frame(result.robot.frame_anchors, true_robot.frame_anchors)
        anchor_rms = float(np.sqrt(np.mean(np.sum((aligned - true_robot.frame_anchors) ** 2, axis=1))))
        test = sample_poses(nominal, 200, np.random.default_rng(args.seed + 1), max_angle=np.deg2rad(1))
        before = cal.pose_errors(nominal, true_robot, test).mean()
        after = cal.pose_errors(result.robot.replace(frame_anchors=aligned), true_robot, test).mean()
        report.update(
            anchor_error_rms_m=anchor_rms,
            pose_error_mean_before_m=float(before),
            pose_error_mean_after_m=float(after),
            pose_error_reduction=float(1 - after / before),
        )
        lines.append(
            f"simulated truth: anchor error {anchor_rms * 1e3:.3f} mm RMS after removing the gauge motion; "
            f"pose error {before * 1e3:.3f} -> {after * 1e3:.3f} mm ({100 * (1 - after / before):.1f}% less)"
        )
    write_json_atomic(os.path.join(args.out, "calibration_report.json"), report)
    write_text_atomic(os.path.join(args.out, "calibration_report.txt"), "\n".join(lines) + "\n")
    written = "calibrated_robot.yaml, calibration_report.json" if result.fit_ok else "calibration_report.json"
    print("\n".join(lines) + f"\nwrote {args.out}/{written}")
    return 0 if result.fit_ok else 1


# ----------------------------------------------------------------------- main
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
        p.add_argument(
            "--robot",
            default="seed",
            help="a preset (seed, seed_crossed, ipanema2) or a robot YAML file (default: seed)",
        )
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
    ws.add_argument("--resolution", type=int, default=40, help="grid cells per axis (default 40)")
    ws.add_argument("--force", type=float, default=0.0, help="extra force box half-width, N (default 0)")
    ws.add_argument("--torque", type=float, default=0.0, help="extra torque box half-width, N m (default 0)")
    ws.add_argument("--out", default="results/workspace", help="output folder")
    tr = add(
        "trajectory",
        "Plan a trajectory through waypoints, check it, write CSV and plots.",
        "cdpr-drake trajectory --waypoints examples/waypoints_tour.yaml --space task --out results/tour",
    )
    tr.add_argument("--waypoints", required=True, help="waypoint YAML file (see examples/)")
    tr.add_argument("--mode", choices=["stop", "through"], help="override every waypoint's mode")
    tr.add_argument("--space", choices=["cable", "task"], help="override the file's space")
    tr.add_argument("--rate", type=float, default=100.0, help="CSV sample rate, Hz (default 100)")
    tr.add_argument("--v-max", type=float, default=None, help="winch cable speed limit, m/s")
    tr.add_argument("--a-max", type=float, default=None, help="winch cable acceleration limit, m/s^2")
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
    sim.add_argument("--mode", choices=["stop", "through"], help="override every waypoint's mode")
    sim.add_argument("--space", choices=["cable", "task"], help="override the file's space")
    sim.add_argument("--config", help="simulation settings YAML (keys of SimulationConfig)")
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
        help="exit 0 even when a cable slackens or a tension leaves its limits (default: exit 1)",
    )
    sim.add_argument(
        "--meshcat", action="store_true", help="print the Meshcat URL and keep serving after the run until Ctrl-C"
    )
    sim.add_argument("--out", default="results/simulate", help="output folder")
    cal = add(
        "calibrate",
        "Calibrate the frame anchors from laser-to-plane distances (real CSV or simulated).",
        "cdpr-drake calibrate --simulate --lasers three --noise 5e-5 --out results/calibration",
    )
    source = cal.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--data",
        help="CSV: a header, then per pose n encoder lengths and k distances (m), optionally the commanded "
        "pose x, y, z (m), roll, pitch, yaw (deg)",
    )
    source.add_argument("--simulate", action="store_true", help="simulate a true robot with anchor errors")
    cal.add_argument("--lasers", choices=["one", "three"], default="three", help="laser rig (default three)")
    cal.add_argument("--poses", type=int, default=60, help="simulated poses (default 60)")
    cal.add_argument("--anchor-error", type=float, default=5e-3, help="simulated anchor error std, m (default 5e-3)")
    cal.add_argument("--noise", type=float, default=5e-5, help="simulated laser noise std, m (default 5e-5)")
    cal.add_argument("--seed", type=int, default=0, help="random seed of the simulation")
    cal.add_argument("--out", default="results/calibration", help="output folder")
    tel = add(
        "teleop",
        "Drive the simulated robot with Meshcat pose sliders, live, in real time.",
        "cdpr-drake teleop --robot seed",
    )
    tel.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: until stopped)")
    tel.add_argument("--host", default="localhost", help="Meshcat's address (default localhost)")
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
    bld.add_argument("--layers", type=int, default=None, help="number of layers (default: the plan's, else 2)")
    bld.add_argument("--config", help="simulation settings YAML (keys of SimulationConfig)")
    bld.add_argument(
        "--allow-violations",
        action="store_true",
        help="exit 0 even when a target (1 mm, 1 deg, no slack, tensions within limits) is missed (default: 1)",
    )
    bld.add_argument("--out", default="results/build", help="output folder")
    demo = add(
        "demo",
        "Run the main job on the built-in defaults: build the default house plan.",
        "cdpr-drake demo --out results/demo",
    )
    demo.add_argument("--out", default="results/demo", help="output folder")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cdpr-drake`` console script.

    Exit status: 0 done; 1 the result breaks the robot's limits or misses its
    targets (see ``--allow-violations``), or a calibration found no fit; 2 bad
    input (one ``error:`` line); 3 an internal error (a bug: ``--verbose``
    shows its traceback); 128 + N stopped by signal N (130 Ctrl-C, 143 SIGTERM,
    129 SIGHUP), with what was computed so far written and marked interrupted.
    """
    import signal
    import threading
    import traceback
    import warnings

    from cdpr_drake import interrupts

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
    except KeyboardInterrupt:
        interrupts.note_keyboard_interrupt()
        name = signal.Signals(interrupts.received() or signal.SIGINT).name
        print(f"error: interrupted ({name}) before a complete set of results was written", file=sys.stderr)
        return interrupts.exit_code()
    except Exception as e:  # noqa: BLE001 - a bug: one line, the traceback on request
        if verbose:
            traceback.print_exc()
        print(
            f"error: internal error ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
            "this is a bug, please report it with the output of --verbose",
            file=sys.stderr,
        )
        return 3
    finally:
        if threading.current_thread() is threading.main_thread():
            for s, handler in previous.items():
                signal.signal(s, handler)


if __name__ == "__main__":
    sys.exit(main())
