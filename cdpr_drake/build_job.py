"""The build job (``cdpr-drake build`` and ``make demo``): plan, check, simulate, write the results.

Writes into the output folder:
  * ``recording.html``: the Meshcat recording (open it in a browser, no server needed);
  * ``bricks.csv``: per brick ``layer, index, x_plan, y_plan, z_plan, yaw_plan, x_sim, y_sim,
    z_sim, yaw_sim`` (m, rad; layers from 1, index in laying order within the layer);
  * ``build_report.json``: counts, mortar length, placement errors, tensions, slack events, times;
  * plots: ``build_layers.png``, ``placement_errors.png``, and the simulation's own
    (``tensions.png``, ``tracking_error.png``, ``fig10_cable_lengths.png``, ``fig11_xyz_predicted_actual.png``).
"""

from __future__ import annotations

import os
import time

import numpy as np

from cdpr_drake.construction.checks import BuildCheck, check_build
from cdpr_drake.construction.plan import BuildingPlan
from cdpr_drake.construction.sequence import BuildSequence, BuildSettings, plan_build
from cdpr_drake.errors import PlanError
from cdpr_drake.robot import CableRobot

DEFAULT_PLAN = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "plan_house.yaml")
"""The default plan, examples/plan_house.yaml of the checkout (the package is installed editable from it)."""


def default_plan_path() -> str:
    if not os.path.exists(DEFAULT_PLAN):
        raise PlanError(f"the default plan {DEFAULT_PLAN} is missing (not a checkout?): pass --plan FILE")
    return DEFAULT_PLAN


CSV_COLUMNS = ("layer", "index", "x_plan", "y_plan", "z_plan", "yaw_plan", "x_sim", "y_sim", "z_sim", "yaw_sim")


def bricks_csv(result) -> str:
    """The text of bricks.csv: one row per brick in laying order (NaN for a brick never released)."""
    rows = [",".join(CSV_COLUMNS)]
    for k, b in enumerate(result.sequence.bricks):
        values = [*result.planned_pose[k], *result.placed_pose[k]]
        rows.append(f"{b.layer + 1},{b.index}," + ",".join(f"{v:.9g}" for v in values))
    return "\n".join(rows) + "\n"


def plan_and_check(
    robot: CableRobot, plan: BuildingPlan, layers: int | None = None, settings: BuildSettings | None = None
) -> tuple[BuildSequence, BuildCheck]:
    """The build sequence and its check; raises PlanError listing the infeasible moves with their bricks."""
    sequence = plan_build(robot, plan, settings, layers)
    check = check_build(robot, sequence)
    if not check.ok:
        shown = check.problems[:8]
        more = f"\n  ... and {len(check.problems) - 8} more" if len(check.problems) > 8 else ""
        raise PlanError(
            f"the build of '{plan.name}' is not feasible for robot '{robot.name}':\n  " + "\n  ".join(shown) + more
        )
    return sequence, check


def run_build(
    robot: CableRobot,
    plan: BuildingPlan,
    out: str,
    layers: int | None = None,
    config=None,
    meshcat=None,
    progress=None,
) -> dict:
    """Plans, checks and simulates the build of ``plan``; writes the results into ``out``; returns the report."""
    from pydrake.geometry import Meshcat, MeshcatParams

    from cdpr_drake import plotting
    from cdpr_drake.diagrams.build import build_report, simulate_build
    from cdpr_drake.io_utils import write_json_atomic, write_text_atomic

    wall0 = time.perf_counter()
    sequence, check = plan_and_check(robot, plan, layers)
    t_plan = time.perf_counter() - wall0
    if meshcat is None:
        params = MeshcatParams()
        params.host = "localhost"
        meshcat = Meshcat(params)
    result = simulate_build(robot, sequence, config, meshcat=meshcat, record=True, progress=progress)
    os.makedirs(out, exist_ok=True)
    report = build_report(result)
    report["planning_seconds"] = t_plan
    report["wall_seconds"] = time.perf_counter() - wall0  # planning, checking, simulating (with drawing)
    report["simulation_wall_seconds"] = result.wall_seconds
    report["planned_tension_range_n"] = [check.min_tension, check.max_tension]
    report["carried_brick_min_clearance_m"] = check.min_carried_clearance
    report["targets"] = {
        "placement_within_1mm": bool(
            report["placement_error_max_m"] is not None and report["placement_error_max_m"] <= 1e-3
        ),
        "yaw_within_1deg": bool(
            report["yaw_error_max_rad"] is not None and report["yaw_error_max_rad"] <= np.radians(1.0)
        ),
        "no_slack": report["slack_events"] == 0,
        "tensions_within_limits": bool(
            report["min_tension_n"] >= float(robot.f_min.min()) and report["max_tension_n"] <= float(robot.f_max.max())
        ),
        "all_bricks_placed": report["bricks_placed"] == report["bricks_planned"],
    }
    write_text_atomic(os.path.join(out, "bricks.csv"), bricks_csv(result))
    write_json_atomic(os.path.join(out, "build_report.json"), report)
    write_text_atomic(os.path.join(out, "recording.html"), meshcat.StaticHtml())
    plotting.build_figures(result, out)
    plotting.simulation_figures(result.log, robot, out)
    return report


def summary(report: dict, out: str) -> str:
    """One screen: what was built, how well, how fast, where the files are."""
    mm = 1e3
    t = report["targets"]

    def mark(ok: bool) -> str:
        return "met" if ok else "MISSED"

    state = "INTERRUPTED: the results hold what was built before the interruption\n" if report["interrupted"] else ""

    def mm_or_dash(value) -> str:
        return "-" if value is None else f"{value * mm:.3f} mm"

    yaw = "-" if report["yaw_error_max_rad"] is None else f"{np.degrees(report['yaw_error_max_rad']):.3f} deg"
    return (
        f"{state}built '{report['plan']}' with robot '{report['robot']}': {report['bricks_placed']} of "
        f"{report['bricks_planned']} bricks in {report['layers']} layers {report['bricks_per_layer']} "
        f"({report['cut_bricks']} cut), {report['mortar_length_m']:.3f} m of mortar bead\n"
        f"  placement error: RMS {mm_or_dash(report['placement_error_rms_m'])}, max "
        f"{mm_or_dash(report['placement_error_max_m'])} ({mark(t['placement_within_1mm'])}: <= 1 mm); yaw max "
        f"{yaw} ({mark(t['yaw_within_1deg'])}: <= 1 deg)\n"
        f"  tensions {report['min_tension_n']:.2f} .. {report['max_tension_n']:.2f} N "
        f"({mark(t['tensions_within_limits'])}: within limits), slack events {report['slack_events']} "
        f"({mark(t['no_slack'])}: none)\n"
        f"  simulated {report['sim_seconds']:.1f} s in {report['wall_seconds']:.1f} s wall "
        f"({report['sim_seconds_per_wall_second']:.1f} simulated s per wall s while simulating, with drawing)\n"
        f"  wrote {out}/recording.html, bricks.csv, build_report.json, build_layers.png, placement_errors.png, "
        "tensions.png, tracking_error.png, fig10_cable_lengths.png, fig11_xyz_predicted_actual.png"
    )
