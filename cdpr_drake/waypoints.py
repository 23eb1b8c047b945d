"""Waypoint files (YAML, safe loader): the moves a trajectory goes through.

Schema (SI units; angles in degrees at this edge)::

    space: cable            # cable (the paper's cable-space cubics) or task (straight lines)
    mode: stop              # default for every waypoint: stop or through
    time_scaling: quintic   # task space: cubic or quintic
    waypoints:
      - {name: start, xyz: [0.0, 0.0, 0.15], rpy_deg: [0, 0, 0]}
      - {name: A, xyz: [0.1, 0.05, 0.2], duration: 2.0, mode: through}
      - {name: B, xyz: [0.0, 0.0, 0.15], time: 5.0}

A waypoint's time is ``time`` (absolute, s) or ``duration`` after the previous
one; the first waypoint is at ``time`` or 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import yaml

from cdpr_drake.errors import TrajectoryError
from cdpr_drake.trajectory import MODES, TIME_SCALINGS, Waypoint

_TOP_KEYS = {"space", "mode", "time_scaling", "waypoints", "robot"}
_POINT_KEYS = {"name", "xyz", "rpy_deg", "time", "duration", "mode"}


@dataclass(frozen=True)
class WaypointPlan:
    """A waypoint file's content."""

    waypoints: list[Waypoint]
    space: str = "cable"
    time_scaling: str = "quintic"
    robot: str | None = None


def _numbers(value, count: int, where: str) -> np.ndarray:
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(f"{where}: expected {count} numbers, got {value!r}") from None
    if v.shape != (count,) or not np.all(np.isfinite(v)):
        raise TrajectoryError(f"{where}: expected {count} finite numbers, got {value!r}")
    return v


def plan_from_dict(data, source: str = "waypoints") -> WaypointPlan:
    """Builds a plan from the schema's mapping; every error names ``source`` and the item."""
    if not isinstance(data, dict):
        raise TrajectoryError(f"{source}: expected a mapping with a 'waypoints' list")
    unknown = sorted(set(map(str, data)) - _TOP_KEYS)
    if unknown:
        raise TrajectoryError(f"{source}: field '{unknown[0]}': unknown field")
    space = data.get("space", "cable")
    if space not in ("cable", "task"):
        raise TrajectoryError(f"{source}: field 'space': expected cable or task, got {space!r}")
    default_mode = data.get("mode", "stop")
    if default_mode not in MODES:
        raise TrajectoryError(f"{source}: field 'mode': expected stop or through, got {default_mode!r}")
    scaling = data.get("time_scaling", "quintic")
    if scaling not in TIME_SCALINGS:
        raise TrajectoryError(f"{source}: field 'time_scaling': expected cubic or quintic, got {scaling!r}")
    items = data.get("waypoints")
    if not isinstance(items, list) or len(items) < 2:
        raise TrajectoryError(f"{source}: field 'waypoints': expected a list of at least two waypoints")
    waypoints: list[Waypoint] = []
    for i, item in enumerate(items):
        where = f"{source}: waypoint {i}"
        if not isinstance(item, dict):
            raise TrajectoryError(f"{where}: expected a mapping with xyz (and rpy_deg, time or duration)")
        bad = sorted(set(map(str, item)) - _POINT_KEYS)
        if bad:
            raise TrajectoryError(f"{where}: field '{bad[0]}': unknown field")
        name = str(item.get("name", i))
        where = f"{source}: waypoint {name}"
        if "xyz" not in item:
            raise TrajectoryError(f"{where}: field 'xyz': missing")
        xyz = _numbers(item["xyz"], 3, f"{where}: field 'xyz'")
        rpy = np.deg2rad(_numbers(item.get("rpy_deg", [0, 0, 0]), 3, f"{where}: field 'rpy_deg'"))
        if "time" in item and "duration" in item:
            raise TrajectoryError(f"{where}: give time or duration, not both")
        if "time" in item:
            t = float(_numbers([item["time"]], 1, f"{where}: field 'time'")[0])
        elif "duration" in item and i > 0:
            d = float(_numbers([item["duration"]], 1, f"{where}: field 'duration'")[0])
            if d <= 0:
                raise TrajectoryError(f"{where}: field 'duration': must be positive")
            t = waypoints[-1].time + d
        elif i == 0:
            t = 0.0
        else:
            raise TrajectoryError(f"{where}: needs a time or a duration")
        if waypoints and t <= waypoints[-1].time:
            raise TrajectoryError(f"{where}: time {t:g} s is not after the previous waypoint's")
        mode = item.get("mode", default_mode)
        if mode not in MODES:
            raise TrajectoryError(f"{where}: field 'mode': expected stop or through, got {mode!r}")
        waypoints.append(Waypoint(np.r_[xyz, rpy], t, mode, name))
    robot = data.get("robot")
    return WaypointPlan(waypoints, space, scaling, None if robot is None else str(robot))


def load_waypoints(path: str) -> WaypointPlan:
    """Reads a waypoint YAML file (safe loader)."""
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except FileNotFoundError:
        raise TrajectoryError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise TrajectoryError(f"{path}: cannot be read ({e})") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        raise TrajectoryError(f"{path}: not valid YAML{f' at line {mark.line + 1}' if mark else ''}") from None
    return plan_from_dict(data, source=path)


def build_trajectory(robot, plan: WaypointPlan, mode: str | None = None, space: str | None = None):
    """The plan's trajectory: cable-space spline (n rows) or task-space path (6 rows).

    ``mode`` overrides every interior waypoint's mode; ``space`` the plan's space.
    """
    from cdpr_drake.trajectory import cable_space_spline, check_waypoints_reachable, task_space_path

    waypoints = plan.waypoints
    if mode is not None:
        if mode not in MODES:
            raise TrajectoryError(f"mode: expected stop or through, got {mode!r}")
        waypoints = [Waypoint(w.pose, w.time, mode, w.name) for w in waypoints]
    space = space or plan.space
    check_waypoints_reachable(robot, waypoints)
    if space == "cable":
        return cable_space_spline(robot, waypoints), "cable"
    if space == "task":
        return task_space_path(robot, waypoints, plan.time_scaling), "task"
    raise TrajectoryError(f"space: expected cable or task, got {space!r}")
