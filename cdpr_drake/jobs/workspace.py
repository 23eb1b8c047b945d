"""The workspace job (``cdpr-drake workspace``): compute the wrench-feasible workspace, write its files.

Writes ``workspace.json`` (the summary), ``workspace_slices.png``,
``workspace_3d.png`` and ``workspace.html`` (a Meshcat point cloud).
"""

from __future__ import annotations

import os
import time

import numpy as np

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.files import staged_results, write_json_atomic, write_text_atomic
from cdpr_drake.kinematics.conditioning import conditioning
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics.tensions import tension_distribution
from cdpr_drake.statics.workspace import WorkspaceResult, compute_workspace, wrench_box
from cdpr_drake.views import plots
from cdpr_drake.views.meshcat_scene import frame_the_robot, make_meshcat, workspace_point_cloud


def workspace_job(
    robot: CableRobot,
    out: str,
    orientations: np.ndarray,
    resolution: int = 40,
    force: float = 0.0,
    torque: float = 0.0,
    progress=None,
) -> tuple[dict, WorkspaceResult]:
    """Computes the workspace at ``orientations`` (K, 3) rpy (rad) and writes the files; (summary, result).

    The files replace an earlier set in ``out`` only once all are written (``workspace.json`` last).
    Raises ConfigError for more than 1000 orientations or an angle beyond +-360 deg, a resolution outside
    2 .. 400 cells per axis, and a wrench box half-width outside 0 .. 1e8."""
    if np.any(np.abs(orientations) > 2 * np.pi):
        raise ConfigError("--orientation: angles beyond +-360 deg")
    if len(orientations) > 1000:
        raise ConfigError(f"--orientation: {len(orientations)} orientations, more than 1000")
    if resolution < 2 or resolution > 400:
        raise ConfigError(f"--resolution: expected 2..400 cells per axis, got {resolution}")
    for name, value in (("force", force), ("torque", torque)):
        if not 0 <= value <= 1e8:
            raise ConfigError(f"--{name}: expected a half-width in 0 .. 1e8, got {value:g}")
    t0 = time.perf_counter()
    result = compute_workspace(
        robot, resolution, orientations=orientations, wrench_half_widths=wrench_box(force, torque), progress=progress
    )
    summary = {"robot": robot.name, **result.summary(), "wall_seconds": time.perf_counter() - t0}
    with staged_results(out, "workspace.json") as staging:  # an earlier set stays whole until this one is
        write_json_atomic(os.path.join(staging, "workspace.json"), summary)
        plots.workspace_slices(result, robot, os.path.join(staging, "workspace_slices.png"))
        plots.workspace_3d(result, robot, os.path.join(staging, "workspace_3d.png"))
        meshcat = make_meshcat("localhost")
        frame_the_robot(meshcat, robot)
        workspace_point_cloud(meshcat, result)
        write_text_atomic(os.path.join(staging, "workspace.html"), meshcat.StaticHtml())
    return summary, result


def model_notes(robot: CableRobot) -> list[str]:
    """What the workspace's model leaves out of this robot: winches weaker than f_max, heavy cables."""
    notes = []
    deliverable = robot.torque_max / robot.spool_radius
    if np.any(deliverable < robot.f_max):
        notes.append(
            f"  note: tensions up to f_max ({robot.f_max.max():g} N) are taken; the winches pull at most "
            f"{deliverable.min():.4g} N (torque_max / spool_radius), so poses near the edge may need more "
            "torque than they have (the trajectory check applies the torque)"
        )
    if np.any(robot.cable_weight > 0):
        notes.append(
            f"  note: the cables are straight here; their weight ({robot.cable_weight.max():g} N/m) is not "
            "taken (the sag functions and cable_model: catenary take it)"
        )
    return notes


def workspace_summary(summary: dict, result: WorkspaceResult, robot: CableRobot, resolution: int, out: str) -> str:
    fractions = ", ".join(f"{k} {100 * v:.0f}%" for k, v in summary["fraction_per_criterion"].items())
    text = (
        f"workspace of '{robot.name}': {result.volume * 1e3:.3f} litres on a {resolution}^3 grid "
        f"({result.seconds:.2f} s)\n  grid points passing: {fractions}\n"
        f"  median capacity margin {_number(summary['capacity_margin_median'], 'N')} (how much more wrench the cables "
        "could take in their weakest direction, on top of gravity and the wrench box, with every tension within "
        "[f_min, f_max]: N, or N m where a torque is the weakest; > 0 inside the wrench-feasible workspace), "
        f"median condition number {_number(summary['condition_number_median'])}\n"
        f"  interference: cables closer than {1e3 * summary['cable_diameter_m']:.2g} mm touch (the rope sized for "
        f"f_max)\n  wrote {out}/workspace.json, "
        "workspace_slices.png, workspace_3d.png, workspace.html (Meshcat point cloud)"
    )
    head, rest = text.split("\n", 1)
    return "\n".join([head, *model_notes(robot), rest])


def _number(value: float | None, unit: str = "") -> str:
    """A summary number for people: 4 significant digits, or "none" where no grid point passed."""
    if value is None or not np.isfinite(value):
        return "none (no grid point passed)"
    return f"{value:.4g}{' ' + unit if unit else ''}"


def empty_workspace_reason(
    robot: CableRobot, orientations: np.ndarray, force: float, torque: float, fractions: dict[str, float]
) -> str:
    """Why no grid point passed, from what limits it: a singular design, the tension limits against the
    weight, a criterion no grid point passes (``fractions``: the share of points passing each), or the
    orientations and wrench box asked for."""
    home = robot.home_pose
    where = f"at no grid point can '{robot.name}' hold the platform"
    report = conditioning(robot, home)
    if report.singular:
        return f"the workspace is empty: {where}; at home its design is {report.verdict()}"
    if not tension_distribution(robot, home, method="qp", compute_violation=False).feasible:
        return (
            f"the workspace is empty: {where}; even at home no tensions in [{robot.f_min.min():g}, "
            f"{robot.f_max.max():g}] N hold its {robot.mass:g} kg against gravity (raise f_max or lower f_min)"
        )
    asked = []
    if np.any(orientations != 0):
        asked.append("a smaller angle")
    if force > 0 or torque > 0:
        asked.append("a smaller --force or --torque")
    hint = f" (try {' or '.join(asked)})" if asked else ""
    nowhere = [name for name, share in fractions.items() if share == 0]
    if nowhere:
        shares = ", ".join(f"{name} {100 * share:.0f}%" for name, share in fractions.items())
        return (
            f"the workspace is empty: no grid point of '{robot.name}' passes {' or '.join(nowhere)} "
            f"({shares} of the points pass){hint}"
        )
    return f"the workspace is empty: {where} at the orientations and wrench box asked for{hint}"
