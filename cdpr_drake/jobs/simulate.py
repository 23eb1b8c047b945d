"""The simulate job (``cdpr-drake simulate``): a plan run in the Drake station, its files and its summary.

Writes into the output folder ``metrics.json`` (last: a folder holding one
holds the whole set), ``recording.html``, ``diagram.dot`` and the plots of
:func:`cdpr_drake.views.plots.simulation_figures`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common import interrupts
from cdpr_drake.common.errors import CdprError, ConfigError, TrajectoryError
from cdpr_drake.common.files import PARTIAL_FOLDER, staged_results, write_json_atomic, write_text_atomic
from cdpr_drake.common.input_checks import parse_integer, parse_number, short
from cdpr_drake.diagrams.controllers import controller_factory
from cdpr_drake.diagrams.lcm_loop import run_over_lcm
from cdpr_drake.diagrams.loop import LoopOptions, build_diagram
from cdpr_drake.diagrams.simulation import limit_violations, run, slack_events
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.checks import check_trajectory
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.planning.waypoints import build_trajectory, load_waypoints
from cdpr_drake.settings.fault_schedule import Fault, FaultSchedule
from cdpr_drake.settings.scenario import Scenario
from cdpr_drake.settings.simulation import SimulationConfig, default_settings, load_config
from cdpr_drake.views import plots
from cdpr_drake.views.meshcat_scene import make_meshcat

WALL_SECONDS_PER_CABLE_STEP = 150e-6
"""About what one cable step of an 8-cable station costs on a 2-core machine with drawing (s), for the note."""
LONG_RUN_S = 300.0
"""A run expected to take longer than this (s) is announced before it starts."""
MAX_RUN_S = 3600.0
"""A run expected to take longer than this (s) is refused unless asked for (``long``, ``--long``)."""


def expected_wall_seconds(steps: float, n_cables: int) -> float:
    """About what ``steps`` cable steps of an ``n_cables`` station take here, with drawing (s): generous, so a
    refusal is never a surprise."""
    return steps * WALL_SECONDS_PER_CABLE_STEP * n_cables / 8


def rate_note(loop: dict, n_cables: int, wall_per_second: float | None = None, time_step: float | None = None) -> str:
    """How ``control_period: auto`` chose the rate (metrics.json's ``loop``) and what it costs: the rate, why,
    the rates tried below it, and the wall time a simulated second takes (``wall_per_second``, measured;
    else an estimate from the cable step ``time_step``, s) against 1 kHz's control ticks."""
    rate = loop["control_rate_hz"]
    slower = [t for t in loop["rates_tried"] if t["rate_hz"] < rate - 1e-9]
    tried = "; ".join(
        f"{t['rate_hz']:g} Hz "
        + (
            t["note"][:60]
            if t.get("note")
            else f"margin {t['gain_margin']:.2f}, platform damping {t['platform_damping']:.3f}"
        )
        for t in slower
    )
    if wall_per_second is not None:
        cost = f"{wall_per_second:.2g} s of wall time per simulated second, measured"
    else:
        steps = 1.0 / time_step if time_step else rate  # cable steps per simulated second
        cost = f"up to about {expected_wall_seconds(steps, n_cables):.2g} s of wall time per simulated second"
    return (
        f"{rate:g} Hz chosen by control_period: auto ({loop['rate_choice']})"
        + (f"; slower: {tried}" if tried else "")
        + f"; {cost} ({rate / 1000:g} x the 1 kHz loop's control ticks)"
    )


def check_run_length(seconds: float, steps: float, long: bool, what: str) -> None:
    """Refuses (ConfigError) a run ``seconds`` would take past :data:`MAX_RUN_S` unless ``long``."""
    if seconds > MAX_RUN_S and not long:
        raise ConfigError(
            f"this run would take about {seconds / 3600:.3g} h ({steps:.3g} {what}); runs over an hour are refused "
            "unless asked for: --long (long=True) runs it, or shorten the plan, or lengthen the cable step"
        )


@dataclass(frozen=True)
class SimulateResult:
    """The metrics written to metrics.json, the Meshcat that drew the run (to serve it on) and the folder
    the set went to (``out``, or ``out/interrupted`` when an interrupted run left an earlier complete set)."""

    metrics: dict
    meshcat: Meshcat
    folder: str = ""


def load_settings(
    path: str | None, robot_name: str | None = None, controller: str | None = None, *, build: bool = False
) -> SimulationConfig:
    """The settings shipped for the preset ``robot_name`` (:func:`cdpr_drake.settings.simulation.default_settings`;
    the defaults for another robot), with the settings file at ``path`` laid over them
    (:func:`cdpr_drake.settings.simulation.load_config`: what it leaves out stays the robot's), and with
    ``controller`` (a registered name or ``package.module:NAME``) that controller; ``build``: a build's
    (its tension margin)."""
    shipped = default_settings(robot_name or "", build=build)
    config = load_config(path, shipped) if path is not None else shipped
    return config if controller is None else config.replace(controller=controller)


DEFAULT_ROBOT = "seed"
"""The robot of a command given none (and no waypoint file naming one)."""


def plan_motion(
    robot_name_or_file: str | None, waypoints: str | None, mode: str | None = None, space: str | None = None
) -> tuple[CableRobot, PiecewisePolynomial, str]:
    """(robot, trajectory, space) of a waypoint file, or the default move. The robot: the one named (a preset
    or a file), else the waypoint file's own, else the seed."""
    if waypoints is None:
        robot = CableRobot.load(robot_name_or_file or DEFAULT_ROBOT)
        return robot, default_trajectory(robot), "task"
    plan = load_waypoints(waypoints)
    robot = CableRobot.load(robot_name_or_file or plan.robot or DEFAULT_ROBOT)
    traj, space = build_trajectory(robot, plan, mode=mode, space=space)
    return robot, traj, space


def default_move_note(robot: CableRobot, trajectory: PiecewisePolynomial) -> str:
    """Where the default move goes, and why it starts where it does (a line ``simulate`` prints)."""
    start = trajectory.value(trajectory.start_time()).ravel()[:6]
    end = trajectory.value(trajectory.end_time()).ravel()[:6]
    if robot.name in ("seed", "seed_crossed"):
        why = "the paper's P0 to P1"
    elif np.allclose(start, robot.home_pose):
        why = "from its home pose"
    else:
        why = (
            "from the held pose nearest its home pose (at home its cables do not hold the platform with a "
            "capacity margin of 5 % of its weight)"
        )
    return (
        f"the default move: xyz {np.round(start[:3], 4).tolist()} -> {np.round(end[:3], 4).tolist()} m in "
        f"{trajectory.end_time() - trajectory.start_time():.3g} s with its holds, {why}"
    )


def scenario_robot(scenario: Scenario) -> CableRobot:
    """The robot ``scenario`` runs: the one it names, else its waypoint file's, else the seed."""
    named = scenario.robot or (load_waypoints(scenario.waypoints).robot if scenario.waypoints else None)
    return CableRobot.load(named or DEFAULT_ROBOT)


def parse_faults(specs: list[str], robot: CableRobot) -> FaultSchedule:
    """Faults from ``KIND:CABLE:TIME[:VALUE]`` texts; CABLE is a cable's name or index."""
    faults = []
    for spec in specs:
        parts = spec.split(":")
        if len(parts) not in (3, 4):
            raise CdprError(f"--fault {short(spec)}: expected KIND:CABLE:TIME[:VALUE], e.g. cable_break:top_pp:1.5")
        kind, cable, time_s = parts[:3]
        names = list(robot.cable_names)
        number = parse_integer(cable)  # ASCII digits only: str.isdigit takes "²" and Arabic-Indic digits
        index = names.index(cable) if cable in names else (number if number is not None else -1)
        if not 0 <= index < robot.n_cables:
            raise CdprError(f"--fault {short(spec)}: no cable {short(cable)}; the cables are {', '.join(names)}")
        parsed = [parse_number(text) for text in [time_s, *parts[3:]]]
        values = [v for v in parsed if v is not None]
        if len(values) != len(parsed):
            raise CdprError(f"--fault {short(spec)}: TIME and VALUE must be finite numbers in ASCII digits")
        try:
            faults.append(Fault(kind, index, *values))
        except CdprError as e:
            raise CdprError(f"--fault {short(spec)}: {e}") from None
    schedule = FaultSchedule(tuple(faults))
    schedule.check(robot.n_cables)
    return schedule


def simulate_job(
    robot: CableRobot,
    trajectory: PiecewisePolynomial,
    space: str,
    config: SimulationConfig,
    out: str,
    *,
    live: bool = False,
    faults: FaultSchedule | None = None,
    progress=None,
    announce=print,
    allow_violations: bool = False,
    long: bool = False,
    controller: str = "",
    t_final: float | None = None,
    meshcat_host: str = "localhost",
) -> SimulateResult:
    """Simulates, then writes the plots, diagram.dot, recording.html and (last) metrics.json into ``out``.

    The plan is checked first, as ``cdpr-drake trajectory`` checks it
    (:func:`cdpr_drake.planning.checks.check_trajectory`: lengths, tensions with
    the motion's inertia, winch torques, the frame); a plan that breaks a limit is
    refused with the finding unless ``allow_violations``. The set is written
    beside an earlier one and replaces it only when complete (``metrics.json``
    last; :func:`cdpr_drake.common.files.staged_results`), so a full disk or a
    failure leaves the earlier result whole. Its
    ``interrupted`` is true when the run was stopped early or a signal came
    while the files were written; ``violations`` lists the robot's limits the
    run broke. ``live``: the scene is drawn in the browser while it runs
    (``announce`` tells the URL first). ``controller``: "" (the settings'), or a user's
    ``module:function`` (:func:`cdpr_drake.diagrams.controllers.controller_factory`).
    ``meshcat_host``: the address Meshcat listens on (this machine only by default).
    """
    t_end = trajectory.end_time() + 0.5 if t_final is None else t_final
    ticks = (t_end - trajectory.start_time()) / config.longest_period()  # before the design: at least one a tick
    check_run_length(expected_wall_seconds(ticks, robot.n_cables), ticks, long, "control ticks")
    if faults is not None:
        faults.check(robot.n_cables, t_end=trajectory.end_time() + 0.5)
    report = check_trajectory(robot, trajectory, space, loop_bandwidth_hz=None, cable_model=config.nominal_cable_model)
    if not report.ok and not allow_violations:
        found = "; ".join(str(v) for v in report.violations[:3])
        more = f" (and {len(report.violations) - 3} more)" if len(report.violations) > 3 else ""
        raise TrajectoryError(
            f"the plan breaks the robot's limits, so it is not simulated: {found}{more}; "
            "--allow-violations simulates it anyway"
        )
    meshcat = make_meshcat(meshcat_host)
    system = controller_factory(controller) if controller else None  # called with the run's resolved settings
    station = build_diagram(
        robot,
        trajectory,
        config,
        LoopOptions(meshcat=meshcat, record=True, live=live, faults=faults),
        space=space,
        controller=system,
        t_final=t_final,
    )
    steps = (t_end - trajectory.start_time()) / station.config.number("time_step")
    expected = expected_wall_seconds(steps, robot.n_cables)
    check_run_length(expected, steps, long, "cable steps")
    if expected > LONG_RUN_S and station.loop is not None:
        announce(
            f"note: the cable step this robot's modes allow is {station.config.number('time_step'):.3g} s "
            f"(the largest stable one {station.loop.stable_step:.3g} s, docs/simulation.md): this run takes about "
            f"{expected / 60:.0f} min"
        )
    if live:
        announce(f"Meshcat: open {meshcat.web_url()} in a browser (simulating now)")
    log = run(station, t_final, progress=progress)
    with interrupts.deferred(), staged_results(out, "metrics.json") as staging:
        write_text_atomic(os.path.join(staging, "diagram.dot"), log.graphviz)
        write_text_atomic(os.path.join(staging, "recording.html"), meshcat.StaticHtml())
        plots.simulation_figures(log, robot, staging)
        m = dict(log.metrics)
        m["violations"] = limit_violations(
            m["slack_events"], m["max_tension_n"], robot, m["max_position_error_m"], m["tracking_tolerance_m"]
        )
        m["interrupted"] = bool(log.interrupted or interrupts.received() is not None)
        staging.partial = m["interrupted"]  # beside an earlier complete set, not over it
        write_json_atomic(os.path.join(staging, "metrics.json"), m)
    return SimulateResult(m, meshcat, staging.folder)


def scenario_job(scenario: Scenario, out: str, **kwargs) -> SimulateResult | LcmResult:
    """Runs a :class:`cdpr_drake.settings.scenario.Scenario`: the direct loop (:func:`simulate_job`,
    ``kwargs`` passed on), or with ``hardware.enabled`` the loop over LCM against the driver simulator
    (:func:`lcm_job`)."""
    robot, traj, space = plan_motion(scenario.robot, scenario.waypoints or None, scenario.mode or None,
                                     scenario.space or None)  # fmt: skip
    config = scenario.config()
    faults = parse_faults([f.spec() for f in scenario.faults], robot) if scenario.faults else None
    if scenario.hardware.enabled:
        if not scenario.hardware.driver_simulator:
            raise CdprError(
                "scenario hardware.driver_simulator false: the command line runs the LCM loop only against the "
                "driver simulator; drive a real robot from Python: build_diagram(..., hardware=True, lcm=DrakeLcm(url))"
            )
        if faults is not None or scenario.controller:
            raise CdprError("scenario hardware: faults and a user's controller run in the direct loop only")
        t_end = traj.end_time() + 0.5 if scenario.t_final is None else scenario.t_final
        ticks = (t_end - traj.start_time()) / config.longest_period()
        check_run_length(expected_wall_seconds(ticks, robot.n_cables), ticks, kwargs.get("long", False), "ticks")
        return lcm_job(robot, traj, space, config, out, scenario.hardware.lcm_url, scenario.t_final)
    return simulate_job(robot, traj, space, config, out, faults=faults, controller=scenario.controller,
                        t_final=scenario.t_final, **kwargs)  # fmt: skip


@dataclass(frozen=True)
class LcmResult:
    """The metrics of a loop run over LCM (metrics.json)."""

    metrics: dict


def lcm_job(robot, trajectory, space, config, out: str, url: str, t_final: float | None) -> LcmResult:
    """The default loop through the LCM hardware interface against the driver simulator, and the direct loop
    for comparison; writes metrics.json."""
    if not url.startswith("memq://") and "ttl=0" not in url:
        raise CdprError(f"hardware.lcm_url {short(url)}: only memq:// or a udpm:// URL with ttl=0 (this host) here")
    over = run_over_lcm(robot, trajectory, config, url=url, t_final=t_final)
    direct = run(build_diagram(robot, trajectory, config, space=space), t_final)
    m = {
        "robot": robot.name,
        "lcm_url": url,
        "max_position_error_m": over.max_position_error_m,
        "rms_position_error_m": over.rms_position_error_m,
        "min_tension_n": float(over.tensions.min()),
        "max_tension_n": float(over.tensions.max()),
        "slack_events": slack_events(over.tensions),
        "direct_max_position_error_m": direct.metrics["max_position_error_m"],
        "direct_rms_position_error_m": direct.metrics["rms_position_error_m"],
        "interrupted": False,
    }
    m["violations"] = limit_violations(m["slack_events"], m["max_tension_n"], robot)
    write_json_atomic(os.path.join(out, "metrics.json"), m)
    return LcmResult(m)


def lcm_summary(m: dict, robot: CableRobot, out: str) -> str:
    """The line ``cdpr-drake simulate --scenario`` prints about a loop run over LCM."""
    mm = 1e3
    return (
        f"'{robot.name}' over LCM ({m['lcm_url']}) against the driver simulator: position error RMS "
        f"{m['rms_position_error_m'] * mm:.3f} mm, max {m['max_position_error_m'] * mm:.3f} mm (the direct loop: "
        f"RMS {m['direct_rms_position_error_m'] * mm:.3f}, max {m['direct_max_position_error_m'] * mm:.3f} mm); "
        f"tensions {m['min_tension_n']:.2f} .. {m['max_tension_n']:.2f} N; wrote {out}/metrics.json"
    )


def exit_rule(m: dict, robot: CableRobot) -> str:
    """The rule a run's exit status follows, with its numbers and what this run did (the same words as
    ``simulate --help`` and docs/simulation.md)."""
    tolerance = m.get("tracking_tolerance_m")
    error = "" if tolerance is None else f", position error <= {tolerance * 1e3:.3g} mm"
    held = "BROKEN: exit 1 unless --allow-violations" if m["violations"] else "all held: exit 0"
    return (
        f"limits a run must hold: no slack cable, tension <= f_max {robot.f_max.max():g} N{error} ({held}; "
        "a dip below f_min with every cable taut is noted, not a failure)"
    )


def simulation_summary(m: dict, robot: CableRobot, out: str) -> str:
    """The lines ``cdpr-drake simulate`` prints about a run's metrics."""
    state = "INTERRUPTED: the files hold the run up to the interruption\n" if m["interrupted"] else ""
    if os.path.basename(os.path.normpath(out)) == PARTIAL_FOLDER and m["interrupted"]:
        state += f"  (the earlier complete set in {os.path.dirname(os.path.normpath(out))} is kept)\n"
    verdict = f"  LIMITS VIOLATED: {'; '.join(m['violations'])}\n" if m["violations"] else ""
    if not m["slack_events"] and m["min_tension_n"] < float(robot.f_min.min()):
        verdict += (
            f"  note: the lowest tension, {m['min_tension_n']:.2f} N, dipped below the planning minimum f_min "
            f"{robot.f_min.min():g} N (the cables stayed taut)\n"
        )
    mm = 1e3
    lines = [
        f"{state}simulated {m['sim_seconds']:.2f} s of '{robot.name}' ({m['space']} space) "
        f"in {m['wall_seconds']:.1f} s (real-time factor {m['realtime_factor']:.1f} with drawing and recording, "
        f"{m['integrator']} at {m['time_step_s'] * mm:g} ms)\n{verdict}"
        f"  position error: RMS {m['rms_position_error_m'] * mm:.3f} mm, "
        f"max {m['max_position_error_m'] * mm:.3f} mm\n"
        f"  orientation error: RMS {m['rms_orientation_error_rad']:.2e} rad, "
        f"max {m['max_orientation_error_rad']:.2e} rad\n"
        f"  tensions {m['min_tension_n']:.2f} .. {m['max_tension_n']:.2f} N "
        f"(planned within f_min {robot.f_min.min():g} .. f_max {robot.f_max.max():g} N), "
        f"slack events {m['slack_events']}\n"
        f"  {exit_rule(m, robot)}\n"
        f"  wrote {out}/metrics.json, recording.html, fig10_cable_lengths.png, fig11_xyz_predicted_actual.png, "
        "tensions.png, tracking_error.png, diagram.dot"
    ]
    loop = m.get("loop") or {}
    if loop.get("checked"):
        met = "met" if loop["targets_met"] else "NOT met (metrics.json: loop.targets_met false)"
        lines.append(
            f"  loop ({m['controller']} at {1 / m['control_period_s']:g} Hz): gain margin {loop['gain_margin']:.2f}, "
            f"least damped mode {loop['least_damped_hz']:.3g} Hz at {loop['least_damped_damping']:.3f}; damping "
            f"and margin targets {met}"
        )
        if loop.get("control_rate_chosen"):
            per_second = m["wall_seconds"] / m["sim_seconds"] if m.get("sim_seconds") else None
            lines.append(f"  control rate {rate_note(loop, robot.n_cables, per_second)}")
    elif loop:
        lines.append("  loop: not checked (a controller System of your own)")
    if np.any(robot.cable_weight > 0) and m.get("cable_model", "straight") == "straight":
        lines.append(
            f"  note: the cables are straight (cable_model: straight); their weight ({robot.cable_weight.max():g} "
            "N/m) is not simulated: cable_model: catenary simulates it"
        )
    for fault in m.get("faults_injected", []):
        delay = fault["detection_delay_s"]
        seen = f"detected after {delay * 1e3:.0f} ms" if fault["detected"] else "NOT detected"
        lines.append(f"  fault {fault['kind']} on {fault['cable']} at {fault['time_s']:g} s: {seen}")
    if "supervisor_stopped_at_s" in m:
        stop = m["supervisor_stopped_at_s"]
        stopped = f"stopped (holding) at {stop:.3f} s" if stop is not None else "no stop"
        lines.append(f"  supervisor: {stopped}; final speed {m['final_state']['speed_mps'] * 1e3:.2f} mm/s")
    return "\n".join(lines)
