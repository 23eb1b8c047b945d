"""The build job (``cdpr-drake build`` and ``make demo``): plan, check, simulate, write the results.

Writes into the output folder:
  * ``recording.html``: the Meshcat recording (open it in a browser, no server needed);
  * ``bricks.csv``: per brick ``layer, index, x_plan, y_plan, z_plan, yaw_plan, x_sim, y_sim,
    z_sim, yaw_sim`` (m, rad; layers from 1, index in laying order within the layer);
  * ``build_report.json``: counts, mortar length, placement errors, tensions, slack events, times,
    ``violations`` (the robot's limits the run broke, in words) and ``interrupted``; strict JSON, where
    ``null`` means "not defined": no brick was laid (errors), or no carried brick came near anything
    (clearance);
  * plots: ``build_layers.png``, ``placement_errors.png``, and the simulation's own
    (``tensions.png``, ``tracking_error.png``, ``fig10_cable_lengths.png``, ``fig11_xyz_predicted_actual.png``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

from cdpr_drake.common import interrupts
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.files import (
    PARTIAL_FOLDER,
    StagedSet,
    claim_output_folder,
    staged_results,
    write_json_atomic,
    write_text_atomic,
)
from cdpr_drake.construction.build_settings import checked_build_settings
from cdpr_drake.construction.checks import BuildCheck, plan_and_check
from cdpr_drake.construction.plan import MAX_LAYERS, BuildingPlan, default_plan_path, load_plan
from cdpr_drake.construction.sequence import BuildSequence
from cdpr_drake.diagrams.construction import BuildResult, build_report, build_targets, simulate_build
from cdpr_drake.diagrams.simulation import limit_violations
from cdpr_drake.jobs.simulate import check_run_length, expected_wall_seconds
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.simulation import SimulationConfig, default_settings
from cdpr_drake.views import plots
from cdpr_drake.views.meshcat_scene import make_meshcat


def build_command(
    robot: CableRobot,
    plan_file: str | None,
    layers: int | None,
    config: SimulationConfig | None,
    out: str,
    *,
    long: bool = False,
    announce: Callable[[str], None],
    progress: Callable[..., None] | None = None,
    build: dict | None = None,
) -> dict:
    """``cdpr-drake build``: claims ``out``, plans and checks the build of ``plan_file`` (None: the default
    house), refuses a simulation expected to take over an hour unless ``long``, then :func:`run_build`.

    ``announce`` is told what happens (the plan, the start of the simulation); ``progress(fraction, note)``
    follows the simulation. ``config`` None: :func:`cdpr_drake.settings.simulation.default_settings` for a
    build. ``build``: build settings over the plan's ``build:`` section (the flags ``--tool-length``, ...;
    checked as that section is). Returns the build report.
    """
    for name, value in (build or {}).items():  # each flag checked as the plan's build: section is, by its name
        checked_build_settings({name: value}, f"--{name.replace('_', '-')}")
    claim_output_folder(out)
    if layers is not None and not 1 <= layers <= MAX_LAYERS:
        raise ConfigError(f"--layers: expected 1 .. {MAX_LAYERS}, got {layers}")
    plan = load_plan_or_default(plan_file)
    if build:
        plan = plan.with_build(**build)
    announce(f"planning the build of '{plan.name}' ({plan_file or 'the default plan'}) and checking every move ...")
    config = config or default_settings(robot, build=True)
    t0 = time.perf_counter()
    planned = plan_and_check(robot, plan, layers, cable_model=config.nominal_cable_model)
    planning_seconds = time.perf_counter() - t0
    sequence = planned[0]
    ticks = sequence.duration / config.longest_period()  # the simulation's cost, before it starts (at least)
    check_run_length(expected_wall_seconds(ticks, robot.n_cables), ticks, long, "control ticks")
    started: list[bool] = []

    def report(fraction: float, note: str = "") -> None:
        if not started:  # the first report comes once the simulator runs
            started.append(True)
            announce(
                f"simulating the build: {len(sequence.bricks)} bricks, {sequence.duration:.1f} s of robot time "
                "(Ctrl-C stops it and keeps what was laid)"
            )
        if progress is not None:
            progress(fraction, note)

    return run_build(
        robot, plan, out, layers, config, progress=report, planned=planned, planning_seconds=planning_seconds
    )


def load_plan_or_default(path: str | None) -> BuildingPlan:
    """The plan in ``path``, or the checkout's default house (examples/plan_house.yaml) when it is None."""
    return load_plan(path if path is not None else default_plan_path())


CSV_COLUMNS = ("layer", "index", "x_plan", "y_plan", "z_plan", "yaw_plan", "x_sim", "y_sim", "z_sim", "yaw_sim")


def bricks_csv(result: BuildResult) -> str:
    """The text of bricks.csv: one row per brick in laying order (NaN for a brick never released)."""
    rows = [",".join(CSV_COLUMNS)]
    for k, b in enumerate(result.sequence.bricks):
        values = [*result.planned_pose[k], *result.placed_pose[k]]
        rows.append(f"{b.layer + 1},{b.index}," + ",".join(f"{v:.9g}" for v in values))
    return "\n".join(rows) + "\n"


def run_build(
    robot: CableRobot,
    plan: BuildingPlan,
    out: str,
    layers: int | None = None,
    config: SimulationConfig | None = None,
    meshcat=None,
    progress=None,
    planned: tuple[BuildSequence, BuildCheck] | None = None,
    planning_seconds: float = 0.0,
) -> dict:
    """Plans, checks and simulates the build of ``plan``; writes the results into ``out``; returns the report.

    The set is written beside an earlier one and replaces it only when complete, ``build_report.json``
    last (:func:`cdpr_drake.common.files.staged_results`), so
    a folder holding one holds the whole set; ``interrupted`` in it is true when
    the run was stopped early or a signal came while the files were written.
    ``planned``: the result of :func:`plan_and_check`, if the caller has it, and ``planning_seconds``
    the time it took (counted in the report's times).
    """
    wall0 = time.perf_counter() - planning_seconds
    config = config or default_settings(robot, build=True)
    if planned is None:
        planned = plan_and_check(robot, plan, layers, cable_model=config.nominal_cable_model)
    sequence, check = planned
    t_plan = time.perf_counter() - wall0
    if meshcat is None:
        meshcat = make_meshcat()
    result = simulate_build(robot, sequence, config, meshcat=meshcat, record=True, progress=progress)
    # A signal now waits until the set is written (the report last); it replaces an earlier set only whole.
    with interrupts.deferred(), staged_results(out, "build_report.json") as staging:
        report = _write_results(robot, sequence, check, result, staging, meshcat, t_plan, wall0, config)
    report["results_folder"] = staging.folder  # not in the file: out, or out/interrupted beside a complete set
    return report


def _write_results(
    robot, sequence, check, result, out: StagedSet, meshcat, t_plan: float, wall0: float, config
) -> dict:
    report_path = os.path.join(out, "build_report.json")
    report = build_report(result)
    report["planning_seconds"] = t_plan
    report["wall_seconds"] = time.perf_counter() - wall0  # planning, checking, simulating (with drawing)
    report["simulation_wall_seconds"] = result.wall_seconds
    report["planned_tension_range_n"] = [check.min_tension, check.max_tension]
    report["planned_with_cable_model"] = config.nominal_cable_model
    report["simulated_with_cable_model"] = config.plant.cable_model
    report["carried_brick_min_clearance_m"] = check.min_carried_clearance
    report["targets"] = build_targets(report, robot)
    report["violations"] = limit_violations(report["slack_events"], report["max_tension_n"], robot)
    write_text_atomic(os.path.join(out, "bricks.csv"), bricks_csv(result))
    write_text_atomic(os.path.join(out, "recording.html"), meshcat.StaticHtml())
    plots.build_figures(result, out)
    # One part per brick: from its pick to the next brick's (the mortar pass before a course included).
    t_end = float(result.log.t[-1])
    picks = sequence.pick_times[1:]
    edges = np.r_[sequence.trajectory.start_time(), picks[picks < t_end], np.nextafter(t_end, np.inf)]
    plots.simulation_figures(result.log, robot, out, segments=edges, part_name="brick")
    report["interrupted"] = bool(report["interrupted"] or interrupts.received() is not None)
    out.partial = report["interrupted"]  # beside an earlier complete set, not over it
    write_json_atomic(report_path, report)  # last: its presence says the set is complete
    return report


def _kept(out: str) -> str:
    """The note that an interrupted set went beside an earlier complete one (``out`` is its folder)."""
    if os.path.basename(os.path.normpath(out)) != PARTIAL_FOLDER:
        return ""
    return f" (the earlier complete set in {os.path.dirname(os.path.normpath(out))} is kept)"


def summary(report: dict, out: str) -> str:
    """One screen: what was built, how well, how fast, where the files are."""
    mm = 1e3
    t = report["targets"]

    def mark(ok: bool) -> str:
        return "met" if ok else "MISSED"

    def mm_or_dash(value) -> str:
        return "-" if value is None else f"{value * mm:.3f} mm"

    yaw = "-" if report["yaw_error_max_rad"] is None else f"{np.degrees(report['yaw_error_max_rad']):.3f} deg"
    if report["interrupted"]:
        built = (
            f"INTERRUPTED after {report['sim_seconds']:.1f} s simulated: the results hold what was laid until then"
            f"{_kept(out)}\n"
            f"laid {report['bricks_placed']} of the {report['bricks_planned']} planned bricks of '{report['plan']}' "
            f"with robot '{report['robot']}' ({report['bricks_placed_per_layer']} per layer), "
            f"{report['mortar_laid_m']:.3f} of {report['mortar_length_m']:.3f} m of mortar bead\n"
        )
    else:
        built = (
            f"built '{report['plan']}' with robot '{report['robot']}': {report['bricks_placed']} of "
            f"{report['bricks_planned']} bricks in {report['layers']} layers {report['bricks_per_layer']} "
            f"({report['cut_bricks']} cut), {report['mortar_length_m']:.3f} m of mortar bead\n"
        )
    rate = report["sim_seconds_per_wall_second"]
    broken = report.get("violations") or []
    verdict = f"  LIMITS VIOLATED: {'; '.join(broken)}\n" if broken else ""
    return (
        built + verdict + f"  placement error: RMS {mm_or_dash(report['placement_error_rms_m'])}, max "
        f"{mm_or_dash(report['placement_error_max_m'])} ({mark(t['placement_within_1mm'])}: <= 1 mm); yaw max "
        f"{yaw} ({mark(t['yaw_within_1deg'])}: <= 1 deg)\n"
        f"  tensions {report['min_tension_n']:.2f} .. {report['max_tension_n']:.2f} N "
        f"({mark(t['tensions_within_limits'])}: within limits), slack events {report['slack_events']} "
        f"({mark(t['no_slack'])}: none)\n"
        f"  cables: planned as {report['planned_with_cable_model']}, simulated as "
        f"{report['simulated_with_cable_model']}; {report['bricks_per_hour'] or 0:.0f} bricks per hour of robot time\n"
        f"  simulated {report['sim_seconds']:.1f} s in {report['wall_seconds']:.1f} s wall "
        f"({'-' if rate is None else f'{rate:.1f}'} simulated s per wall s while simulating, with drawing)\n"
        f"  wrote {out}/recording.html, bricks.csv, build_report.json, build_layers.png, placement_errors.png, "
        "tensions.png, tracking_error.png, fig10_cable_lengths.png, fig11_xyz_predicted_actual.png"
    )
