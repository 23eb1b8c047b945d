"""Waypoint files (YAML, safe loader): the moves a trajectory goes through.

Schema (SI units; angles in degrees at this edge)::

    space: cable            # cable (the paper's cable-space cubics) or task (straight lines)
    mode: stop              # default for every waypoint: stop or through
    time_scaling: quintic   # task space: cubic or quintic
    timing: given           # given (the waypoints' times) or optimal (the fastest within the limits)
    limits: {winch_speed: 0.5, winch_acceleration: 5.0, tension_margin: 1.0}   # for timing: optimal
    waypoints:
      - {name: start, xyz: [0.0, 0.0, 0.15], rpy_deg: [0, 0, 0]}
      - {name: A, xyz: [0.1, 0.05, 0.2], duration: 2.0, mode: through}
      - {name: B, xyz: [0.0, 0.0, 0.15], time: 5.0}

A waypoint's time is ``time`` (absolute, s) or ``duration`` after the previous
one; the first waypoint is at ``time`` or 0. With ``timing: optimal`` (task space
only) the waypoints give no times: each run between stops is timed by
:func:`cdpr_drake.planning.timing.time_waypoints` within ``limits`` (SI units:
m/s, m/s^2, N; ``tension_margin`` default 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import TrajectoryError
from cdpr_drake.planning.timing import TimingLimits, time_waypoints
from cdpr_drake.planning.trajectories import (
    MAX_TIME,
    MIN_DURATION,
    MODES,
    TIME_SCALINGS,
    Waypoint,
    cable_space_spline,
    check_waypoints_reachable,
    task_space_path,
)

_TOP_KEYS = {"space", "mode", "time_scaling", "timing", "limits", "waypoints", "robot"}
_LIMIT_KEYS = {"winch_speed", "winch_acceleration", "tension_margin"}
TIMINGS = ("given", "optimal")
_POINT_KEYS = {"name", "xyz", "rpy_deg", "time", "duration", "mode"}
MAX_WAYPOINTS = 10_000


@dataclass(frozen=True)
class WaypointPlan:
    """A waypoint file's content."""

    waypoints: list[Waypoint]
    space: str = "cable"
    time_scaling: str = "quintic"
    robot: str | None = None
    timing: str = "given"
    limits: dict | None = None  # the file's limits for timing: optimal (SI), or None


_E = TrajectoryError


def plan_from_dict(data, source: str = "waypoints") -> WaypointPlan:
    """Builds a plan from the schema's mapping; every error names ``source`` and the item."""
    input_checks.mapping(data, source, _E, _TOP_KEYS, ("waypoints",))
    space = input_checks.choice(data.get("space", "cable"), f"{source}: field 'space'", _E, ("cable", "task"))
    default_mode = input_checks.choice(data.get("mode", "stop"), f"{source}: field 'mode'", _E, MODES)
    scaling = input_checks.choice(
        data.get("time_scaling", "quintic"), f"{source}: field 'time_scaling'", _E, TIME_SCALINGS
    )
    timing = input_checks.choice(data.get("timing", "given"), f"{source}: field 'timing'", _E, TIMINGS)
    if timing == "optimal" and space != "task":
        raise _E(f"{source}: timing optimal times a task-space path; set space: task")
    limits = None
    if "limits" in data:
        where = f"{source}: field 'limits'"
        input_checks.mapping(data["limits"], where, _E, _LIMIT_KEYS, ())
        limits = {
            key: input_checks.number(value, f"{where}: '{key}'", _E, 0.0, 1e6, unit, lo_open=key != "tension_margin")
            for key, value in data["limits"].items()
            for unit in [{"winch_speed": "m/s", "winch_acceleration": "m/s^2"}.get(key, "N")]
        }
    items = data["waypoints"]
    if not isinstance(items, list) or len(items) < 2:
        raise _E(f"{source}: field 'waypoints': expected a list of at least two waypoints")
    if len(items) > MAX_WAYPOINTS:
        raise _E(f"{source}: field 'waypoints': {len(items)} waypoints, more than the {MAX_WAYPOINTS} a file may hold")
    waypoints: list[Waypoint] = []
    limit = input_checks.MAX_COORDINATE
    for i, item in enumerate(items):
        where = f"{source}: waypoint {i}"
        input_checks.mapping(item, where, _E, _POINT_KEYS, ("xyz",))
        name = input_checks.string(item.get("name", str(i)), f"{where}: field 'name'", _E, 80)
        where = f"{source}: waypoint {name}"
        xyz = input_checks.array(item["xyz"], f"{where}: field 'xyz'", _E, (3,), -limit, limit, "m")
        rpy_deg = input_checks.array(item.get("rpy_deg", [0, 0, 0]), f"{where}: field 'rpy_deg'", _E, (3,), -360, 360)
        if timing == "optimal" and ("time" in item or "duration" in item):
            raise _E(f"{where}: timing optimal sets the times; give no time or duration (or set timing: given)")
        if timing == "optimal":
            t = float(i)  # a placeholder order; the timing sets the times
        elif "time" in item and "duration" in item:
            raise _E(f"{where}: give time or duration, not both")
        elif "time" in item:
            t = input_checks.number(item["time"], f"{where}: field 'time'", _E, 0.0, MAX_TIME, "s")
        elif "duration" in item and i > 0:
            d = input_checks.number(item["duration"], f"{where}: field 'duration'", _E, MIN_DURATION, MAX_TIME, "s")
            t = waypoints[-1].time + d
            if t > MAX_TIME:
                raise _E(f"{where}: ends at {t:.6g} s, after the latest time a plan may reach ({MAX_TIME:g} s)")
        elif i == 0:
            t = 0.0
        else:
            raise _E(f"{where}: needs a time or a duration")
        if timing == "given" and waypoints and t < waypoints[-1].time + MIN_DURATION:
            raise _E(f"{where}: time {t:g} s is not at least {MIN_DURATION:g} s after the previous waypoint's")
        mode = input_checks.choice(item.get("mode", default_mode), f"{where}: field 'mode'", _E, MODES)
        waypoints.append(Waypoint(np.r_[xyz, np.deg2rad(rpy_deg)], t, mode, name))
    robot = data.get("robot")
    if robot is not None:
        robot = input_checks.string(robot, f"{source}: field 'robot'", _E, 4096)
    return WaypointPlan(waypoints, space, scaling, robot, timing, limits)


def load_waypoints(path: str) -> WaypointPlan:
    """Reads a waypoint YAML file (the strict safe loader of :mod:`cdpr_drake.common.input_checks`)."""
    data = input_checks.load_yaml(path, TrajectoryError, max_items=(MAX_WAYPOINTS, "waypoints"))
    return plan_from_dict(data, source=path)


def timing_limits(plan: WaypointPlan, **overrides) -> TimingLimits:
    """The limits of an optimal timing: the plan's ``limits``, with ``overrides`` (not None) winning; an
    error names a limit neither gives."""
    given = {**(plan.limits or {}), **{k: v for k, v in overrides.items() if v is not None}}
    missing = [k for k in ("winch_speed", "winch_acceleration") if k not in given]
    if missing:
        raise TrajectoryError(
            f"timing optimal: no {' or '.join(missing)} given (the file's limits: or --v-max / --a-max)"
        )
    return TimingLimits(given["winch_speed"], given["winch_acceleration"], given.get("tension_margin", 0.0))


def build_trajectory(
    robot,
    plan: WaypointPlan,
    mode: str | None = None,
    space: str | None = None,
    timing: str | None = None,
    limits: TimingLimits | None = None,
):
    """The plan's trajectory: cable-space spline (n rows) or task-space path (6 rows).

    ``mode`` overrides every interior waypoint's mode; ``space`` the plan's space; ``timing`` its timing
    ("optimal": the waypoints' times are replaced by the fastest within ``limits``, default
    :func:`timing_limits`).
    """

    waypoints = plan.waypoints
    if mode is not None:
        if mode not in MODES:
            raise TrajectoryError(f"mode: expected stop or through, got {mode!r}")
        waypoints = [Waypoint(w.pose, w.time, mode, w.name) for w in waypoints]
    space = space or plan.space
    timing = timing or plan.timing
    if timing not in TIMINGS:
        raise TrajectoryError(f"timing: expected given or optimal, got {timing!r}")
    check_waypoints_reachable(robot, waypoints)
    if timing == "optimal":
        if space != "task":
            raise TrajectoryError("timing optimal times a task-space path; use space task")
        return time_waypoints(robot, waypoints, limits or timing_limits(plan))[0], "task"
    if space == "cable":
        return cable_space_spline(robot, waypoints), "cable"
    if space == "task":
        return task_space_path(robot, waypoints, plan.time_scaling), "task"
    raise TrajectoryError(f"space: expected cable or task, got {space!r}")
