"""The job kinds a sweep runs: what each takes as parameters, what it measures, and one run of it.

| kind      | one run                                          | parameters                                |
|-----------|--------------------------------------------------|-------------------------------------------|
| simulate  | a move in the Drake station                      | SimulationConfig fields, a fault, robot.* |
| calibrate | a simulated laser calibration with anchor errors | anchor_error, noise, poses, rig, ...      |
| workspace | volume, conditioning, stiffness of a layout      | resolution, anchor_perturbation, wrench   |
| build     | a building plan planned, checked and simulated   | plan, layers, SimulationConfig fields     |
| callable  | ``module:function`` or ``file.py:function``      | anything                                  |

A run is ``kind.run(robot_name, params, seed) -> {metric: value}``, a pure
function of its arguments: the randomness of a run (anchor errors, poses, the
station's noise through Drake's RandomGenerator) comes from ``seed`` alone.
A user's function is called ``function(robot, params, seed)`` with the loaded
:class:`~cdpr_drake.model.robot.CableRobot` and returns a mapping of its metrics.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import sys
import typing
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.common import RandomGenerator

from cdpr_drake import calibration as cal
from cdpr_drake.common.errors import ExperimentError
from cdpr_drake.construction import load_plan
from cdpr_drake.construction.checks import plan_and_check
from cdpr_drake.construction.plan import default_plan_path
from cdpr_drake.diagrams.construction import build_report, simulate_build
from cdpr_drake.diagrams.controllers import controller_factory
from cdpr_drake.diagrams.loop import LoopOptions, build_diagram, make_simulator
from cdpr_drake.diagrams.simulation import limit_violations, run
from cdpr_drake.kinematics.loop_closure import jacobian
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.planning.waypoints import build_trajectory, load_waypoints
from cdpr_drake.settings.fault_schedule import KINDS as FAULT_KINDS
from cdpr_drake.settings.fault_schedule import Fault, FaultSchedule
from cdpr_drake.settings.simulation import SimulationConfig, default_settings, setting_types, with_settings
from cdpr_drake.statics.tensions import stiffness_matrix
from cdpr_drake.statics.workspace import capacity_margin, compute_workspace, sample_poses, wrench_box

ParamType = Any  # float, int, bool, str or "path" (a file, made absolute against the spec's folder)

LOCAL_MINIMUM_M = 0.5e-3
ENCODER_NOISE_M = 1e-6  # the simulated encoders read exact lengths; the fit is told a micrometre
"""A calibration whose anchors end farther than this (RMS, after removing the gauge motion) from the truth
is a local minimum (the calibration study's threshold)."""


@dataclass(frozen=True)
class JobKind:
    """A job kind. ``parameters``/``metrics``: name -> type (None: a user's function, anything goes);
    ``default_metrics``: the columns when a spec lists none; ``run(robot_name, params, seed) -> metrics``."""

    name: str
    parameters: Mapping[str, ParamType] | None
    metrics: Mapping[str, type] | None
    default_metrics: tuple[str, ...]
    run: Callable[[str, dict, int], dict]


def coerce(value: Any, kind: type | None) -> Any:
    """A metric value as its column's type (None for a missing or non-finite one); a user's metric (kind
    None): a flag stays a flag, a name a name, any other number a float."""
    if value is None:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    if kind is None:
        kind = bool if isinstance(value, bool) else str if isinstance(value, str) else float
    if kind is bool:
        return bool(value)
    if kind is str:
        return str(value)
    number = float(value)
    if not math.isfinite(number):
        return None
    return int(value) if kind is int else number


# ------------------------------------------------------------------ simulate
def _sweep_type(hint: Any) -> ParamType:
    """The type a sweep varies a setting as: a setting that is a number or "auto" (or per-cable gains) varies
    as its number."""
    members = typing.get_args(hint)
    if not members:
        return hint
    return float if float in members else int if int in members else str


_CONFIG_TYPES = {path: _sweep_type(hint) for path, hint in setting_types().items()}
"""The settings a sweep varies, by path ("control_period", "plant.ea_error")."""
ROBOT_FIELDS = (
    "mass",
    "cable_EA",
    "cable_damping",
    "cable_weight",
    "spool_radius",
    "rotor_inertia",
    "spool_viscous_friction",
    "spool_coulomb_friction",
    "torque_max",
    "f_min",
    "f_max",
)
"""Robot fields a sweep may set (``robot.mass``, ``robot.spool_coulomb_friction``: one value for every
cable); the controller and the plant both see them (``ea_error`` is the plant-only stiffness error)."""

_SIMULATE_EXTRA: dict[str, ParamType] = {
    "controller_factory": str,  # a user's controller, package.module:function(robot, config) -> System
    "waypoints": "path",
    "fault_kind": str,
    "fault_cable": int,
    "fault_time": float,
    "fault_value": float,
}
SIMULATE_PARAMETERS: dict[str, ParamType] = {
    **_CONFIG_TYPES,
    **_SIMULATE_EXTRA,
    **{f"robot.{f}": float for f in ROBOT_FIELDS},
}
SIMULATE_METRICS: dict[str, type] = {
    "rms_position_error_m": float,
    "max_position_error_m": float,
    "rms_orientation_error_rad": float,
    "max_orientation_error_rad": float,
    "rms_estimator_error_m": float,
    "min_tension_n": float,
    "max_tension_n": float,
    "slack_events": int,
    "limits_violated": bool,
    "estimator_cold_restarts": int,
    "sim_seconds": float,
    "fault_detected": bool,
    "fault_detection_delay_s": float,
    "static_hold_margin_n": float,
    "static_hold_feasible": bool,
    "supervisor_stopped_at_s": float,
    "supervisor_action": str,
    "final_speed_mps": float,
    "final_at_rest": bool,
}
"""The simulate job's metrics (metrics.json's names); the fault ones are None in a run without a fault."""


def _robot(robot_name: str, params: dict) -> CableRobot:
    robot = CableRobot.load(robot_name)
    changes = {key[6:]: float(v) for key, v in params.items() if key.startswith("robot.")}
    return robot.replace(**changes) if changes else robot


def _config(robot: CableRobot, params: dict, base: SimulationConfig | None = None) -> SimulationConfig:
    changes = {k: v for k, v in params.items() if k in _CONFIG_TYPES}
    return with_settings(base or default_settings(robot), changes, "sweep")


def _fault(robot: CableRobot, params: dict) -> FaultSchedule | None:
    if "fault_cable" not in params:
        if any(k.startswith("fault_") for k in params):
            raise ExperimentError("a fault needs 'fault_cable' (its cable's index) and 'fault_time'")
        return None
    kind = params.get("fault_kind", "cable_break")
    if kind not in FAULT_KINDS:
        raise ExperimentError(f"fault_kind {kind!r}: expected one of {', '.join(FAULT_KINDS)}")
    if "fault_time" not in params:
        raise ExperimentError("a fault needs 'fault_time' (s)")
    cable = int(params["fault_cable"])
    if not 0 <= cable < robot.n_cables:
        raise ExperimentError(f"fault_cable {cable}: the robot has cables 0 .. {robot.n_cables - 1}")
    return FaultSchedule((Fault(kind, cable, float(params["fault_time"]), float(params.get("fault_value", 0.0))),))


def _controller(robot: CableRobot, config: SimulationConfig, params: dict):
    """The user's controller of ``controller_factory`` (None: the settings' own)."""
    spec = params.get("controller_factory")
    return None if not spec else controller_factory(str(spec))  # build_diagram calls it with the resolved settings


def run_simulate(robot_name: str, params: dict, seed: int) -> dict:
    """The default move (or ``waypoints``) in the station, its randomness drawn from ``seed``."""
    robot = _robot(robot_name, params)
    config = _config(robot, params)
    if "waypoints" in params:
        trajectory, space = build_trajectory(robot, load_waypoints(params["waypoints"]))
    else:
        trajectory, space = default_trajectory(robot), "task"
    faults = _fault(robot, params)
    if faults is not None:
        faults.check(robot.n_cables, t_end=trajectory.end_time() + 0.5)
    station = build_diagram(
        robot,
        trajectory,
        config,
        LoopOptions(faults=faults),
        space=space,
        controller=_controller(robot, config, params),
    )
    log = run(station, simulator=make_simulator(station, RandomGenerator(seed)))
    if log.interrupted:  # Ctrl-C stopped the simulation: its metrics describe part of the run
        raise KeyboardInterrupt
    m = dict(log.metrics)
    m["limits_violated"] = bool(
        limit_violations(
            m["slack_events"], m["max_tension_n"], robot, m["max_position_error_m"], m["tracking_tolerance_m"]
        )
    )
    if faults is not None:
        injected = m["faults_injected"][0]
        stopped = m["supervisor_stopped_at_s"]
        m.update(
            fault_detected=injected["detected"],
            fault_detection_delay_s=injected["detection_delay_s"],
            static_hold_margin_n=injected.get("static_hold_margin_n"),
            static_hold_feasible=injected.get("static_hold_feasible"),
            supervisor_stopped_at_s=stopped,
            final_speed_mps=m["final_state"]["speed_mps"],
            final_at_rest=m["final_state"]["at_rest"],
        )
    return m


# ----------------------------------------------------------------- calibrate
CALIBRATE_PARAMETERS: dict[str, ParamType] = {
    "anchor_error": float,
    "noise": float,
    "poses": int,
    "rig": str,
    "lasers": int,
    "fixed_orientation": bool,
    "select_poses": bool,
    "commanded_start": bool,
    "max_angle_deg": float,
    "held_angle_error_deg": float,
}
CALIBRATE_METRICS: dict[str, type] = {
    "anchor_error_rms_m": float,
    "local_minimum": bool,
    "fit_ok": bool,
    "fit_ok_wrong": bool,
    "residual_rms_before_m": float,
    "residual_rms_after_m": float,
    "readings_rms_m": float,
    "rank": int,
    "condition_number": float,
    "evaluations": int,
    "starts_tried": int,
}
"""``local_minimum``: the anchors ended more than :data:`LOCAL_MINIMUM_M` off; ``fit_ok_wrong``: the fit's
flag says otherwise than that."""


def run_calibrate(robot_name: str, params: dict, seed: int) -> dict:
    """One case of the calibration study: anchors off by ``anchor_error`` (m, sigma per axis), ``poses``
    random poses (|angles| <= max_angle_deg) held off by the anchor error and ``held_angle_error_deg``,
    laser readings with ``noise`` (m, sigma); rig "three", "one" or "random" (``lasers`` of them tilted
    10..40 deg anywhere on the bottom face)."""
    nominal = _robot(robot_name, params)
    p = {
        "anchor_error": 5e-3,
        "noise": 5e-5,
        "poses": 60,
        "rig": "three",
        "lasers": 3,
        "fixed_orientation": False,
        "select_poses": False,
        "commanded_start": True,
        "max_angle_deg": 10.0,
        "held_angle_error_deg": 2.0,
        **params,
    }
    rng = np.random.default_rng([seed, 1])
    count, error, fixed = int(p["poses"]), float(p["anchor_error"]), bool(p["fixed_orientation"])
    if not 6 <= count <= 10_000:
        raise ExperimentError(f"poses {count}: expected 6 .. 10000")
    if error < 0 or p["noise"] < 0:
        raise ExperimentError("anchor_error and noise are standard deviations (m): not negative")
    rig = (
        cal.random_laser_rig(nominal, rng, count=int(p["lasers"]))
        if p["rig"] == "random"
        else cal.laser_rig(p["rig"], nominal)
    )
    true = nominal.replace(frame_anchors=nominal.frame_anchors + rng.normal(0, error, nominal.frame_anchors.shape))
    max_angle = np.deg2rad(p["max_angle_deg"])
    if p["select_poses"]:
        candidates = sample_poses(nominal, 10 * count, rng, max_angle=max_angle)
        poses = candidates[cal.select_poses(nominal, candidates, count, rig)]
    else:
        poses = sample_poses(nominal, count, rng, max_angle=max_angle)
    if fixed:
        poses[:, 3:] = 0.0
    tilt = np.deg2rad(p["held_angle_error_deg"])
    held = poses + np.c_[rng.normal(0, error, (count, 3)), rng.normal(0, tilt, (count, 3))]
    if fixed:
        held[:, 3:] = 0.0
    L, d = cal.simulate_laser_measurements(true, held, rig, noise_std=float(p["noise"]), rng=rng)
    start = poses if p["commanded_start"] else None
    # The fit is told the sensors' noise as simulated (the encoders exact: a micrometre).
    result = cal.calibrate_laser_plane(
        nominal, L, d, rig, fixed_orientation=fixed, initial_poses=start,
        reading_noise=max(float(p["noise"]), ENCODER_NOISE_M), length_noise=ENCODER_NOISE_M,
    )  # fmt: skip
    aligned = cal.align_frame(result.robot.frame_anchors, true.frame_anchors)
    anchor = float(np.sqrt(np.mean(np.sum((aligned - true.frame_anchors) ** 2, axis=1))))
    local = anchor > LOCAL_MINIMUM_M
    return {
        "anchor_error_rms_m": anchor,
        "local_minimum": local,
        "fit_ok": result.fit_ok,
        "fit_ok_wrong": result.fit_ok == local,
        "residual_rms_before_m": result.residual_rms_before,
        "residual_rms_after_m": result.residual_rms_after,
        "readings_rms_m": result.readings_rms,
        "rank": result.report.rank,
        "condition_number": result.report.condition_number,
        "evaluations": result.iterations,
        "starts_tried": result.starts_tried,
    }


# ----------------------------------------------------------------- workspace
WORKSPACE_PARAMETERS: dict[str, ParamType] = {
    "resolution": int,
    "anchor_perturbation": float,
    "force": float,
    "torque": float,
    **{f"robot.{f}": float for f in ROBOT_FIELDS},
}
WORKSPACE_METRICS: dict[str, type] = {
    "volume_m3": float,
    "wrench_feasible_volume_m3": float,
    "capacity_margin_median_n": float,
    "condition_number_median": float,
    "condition_number_home": float,
    "min_singular_value_home": float,
    "capacity_margin_home_n": float,
    "rotational_stiffness_min_nm_per_rad": float,
    "translational_stiffness_min_n_per_m": float,
    "max_yaw_held_deg": float,
}
"""``volume_m3``: every criterion (wrench-feasible, cable lengths, no interference, inside the frame) on
the grid at zero orientation; ``wrench_feasible_volume_m3``: wrench-feasible inside the frame only;
the ``_home`` ones and the stiffnesses at the home pose; ``max_yaw_held_deg``: the largest yaw at home
whose capacity margin is still >= 0 (bisection to 0.01 deg, up to 45 deg)."""


def run_workspace(robot_name: str, params: dict, seed: int) -> dict:
    """A layout's workspace and conditioning; ``anchor_perturbation`` (m, sigma per axis) moves each frame
    anchor at random (drawn from ``seed``): a perturbed layout."""
    robot = _robot(robot_name, params)
    sigma = float(params.get("anchor_perturbation", 0.0))
    if sigma < 0:
        raise ExperimentError(f"anchor_perturbation {sigma:g}: a standard deviation (m), not negative")
    if sigma > 0:
        rng = np.random.default_rng([seed, 1])
        robot = robot.replace(frame_anchors=robot.frame_anchors + rng.normal(0, sigma, robot.frame_anchors.shape))
    resolution = int(params.get("resolution", 24))
    if not 4 <= resolution <= 200:
        raise ExperimentError(f"resolution {resolution}: expected 4 .. 200")
    box = wrench_box(float(params.get("force", 0.0)), float(params.get("torque", 0.0)))
    full = compute_workspace(robot, resolution, wrench_half_widths=box)
    feasible = compute_workspace(
        robot, resolution, wrench_half_widths=box, criteria=("wrench_feasible", "inside_frame")
    )
    home = robot.home_pose
    s = np.linalg.svd(jacobian(robot, home), compute_uv=False)
    K = stiffness_matrix(robot, home)
    summary = full.summary()
    return {
        "volume_m3": full.volume,
        "wrench_feasible_volume_m3": feasible.volume,
        "capacity_margin_median_n": summary["capacity_margin_median"],
        "condition_number_median": summary["condition_number_median"],
        "condition_number_home": float(s[0] / s[-1]) if s[-1] > 0 else None,
        "min_singular_value_home": float(s[-1]),
        "capacity_margin_home_n": float(capacity_margin(robot, home[None], box)[0][0]),
        "rotational_stiffness_min_nm_per_rad": float(np.linalg.eigvalsh(K[3:, 3:])[0]),
        "translational_stiffness_min_n_per_m": float(np.linalg.eigvalsh(K[:3, :3])[0]),
        "max_yaw_held_deg": _max_yaw_held(robot, box),
    }


def _max_yaw_held(robot: CableRobot, box: np.ndarray) -> float:
    pose = robot.home_pose.astype(float).copy()
    if capacity_margin(robot, pose[None], box)[0][0] < 0:
        return 0.0
    lo, hi = 0.0, 45.0
    while hi - lo > 0.01:
        mid = (lo + hi) / 2
        pose[5] = robot.home_pose[5] + np.deg2rad(mid)
        lo, hi = (mid, hi) if capacity_margin(robot, pose[None], box)[0][0] >= 0 else (lo, mid)
    return lo


# --------------------------------------------------------------------- build
BUILD_PARAMETERS: dict[str, ParamType] = {"plan": "path", "layers": int, "controller_factory": str, **_CONFIG_TYPES}
BUILD_METRICS: dict[str, type] = {
    "bricks_planned": int,
    "bricks_placed": int,
    "placement_error_rms_m": float,
    "placement_error_max_m": float,
    "yaw_error_max_rad": float,
    "min_tension_n": float,
    "max_tension_n": float,
    "slack_events": int,
    "tracking_error_max_m": float,
    "bricks_per_hour": float,
    "sim_seconds": float,
}


def run_build(robot_name: str, params: dict, seed: int) -> dict:
    """A building plan (``plan``, default the demo's house) planned, checked and simulated without drawing."""
    robot = _robot(robot_name, params)
    config = _config(robot, params, default_settings(robot, build=True))
    plan = load_plan(params.get("plan") or default_plan_path())
    layers = int(params["layers"]) if "layers" in params else None
    sequence, _ = plan_and_check(robot, plan, layers, cable_model=config.nominal_cable_model)
    result = simulate_build(
        robot, sequence, config, generator=RandomGenerator(seed), controller=_controller(robot, config, params)
    )
    if result.log.interrupted:  # Ctrl-C stopped the simulation: its report describes part of the build
        raise KeyboardInterrupt
    report = build_report(result)
    sim = report["sim_seconds"]
    report["bricks_per_hour"] = 3600.0 * report["bricks_placed"] / sim if sim > 0 else None
    return report


# ------------------------------------------------------------------ callable
_FUNCTIONS: dict[tuple[str, str], Callable] = {}


def _last_line(e: BaseException) -> str:
    """A user's exception as the last line Python would print of it: ``Type: message`` (with the line of a
    SyntaxError)."""
    if isinstance(e, SyntaxError):
        return f"SyntaxError: {e.msg} ({os.path.basename(e.filename or '?')}, line {e.lineno})"
    text = str(e).splitlines()[-1] if str(e) else ""
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _user_function(job: str, folder: str) -> Callable:
    """The function of ``module:function`` or ``file.py:function`` (the file relative to ``folder``)."""
    key = (job, folder)
    if key in _FUNCTIONS:
        return _FUNCTIONS[key]
    target, _, attr = job.rpartition(":")
    if not target or not attr.isidentifier():
        raise ExperimentError(f"job {job!r}: expected a kind ({', '.join(BUILT_IN)}) or module:function")
    if target.startswith("."):
        raise ExperimentError(f"job {job!r}: a relative module name; give package.module:function or file.py:function")
    if target.endswith(".py"):
        path = target if os.path.isabs(target) else os.path.join(folder, target)
        if not os.path.isfile(path):
            raise ExperimentError(f"job {job!r}: no such file {path}")
        name = f"cdpr_sweep_{zlib.crc32(os.path.abspath(path).encode()):08x}"
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as e:  # the user's file failed: their error, its last line, not the project's bug
            del sys.modules[name]
            raise ExperimentError(f"job {job!r}: {target} failed at import: {_last_line(e)}") from None
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as e:
            raise ExperimentError(f"job {job!r}: cannot import {target} ({e})") from None
        except Exception as e:  # the user's module failed at import: their error
            raise ExperimentError(f"job {job!r}: {target} failed at import: {_last_line(e)}") from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise ExperimentError(f"job {job!r}: {target} has no function {attr}")
    _FUNCTIONS[key] = fn
    return fn


def _callable_kind(job: str, folder: str) -> JobKind:
    def run_user(robot_name: str, params: dict, seed: int) -> dict:
        result = _user_function(job, folder)(CableRobot.load(robot_name), dict(params), int(seed))
        if not isinstance(result, Mapping):
            raise ExperimentError(f"{job} returned {type(result).__name__}, not a mapping of metrics")
        return dict(result)

    return JobKind(job, None, None, (), run_user)


BUILT_IN: dict[str, JobKind] = {
    "simulate": JobKind(
        "simulate",
        SIMULATE_PARAMETERS,
        SIMULATE_METRICS,
        tuple(m for m in SIMULATE_METRICS if not m.startswith(("fault", "static", "supervisor", "final"))),
        run_simulate,
    ),
    "calibrate": JobKind("calibrate", CALIBRATE_PARAMETERS, CALIBRATE_METRICS, tuple(CALIBRATE_METRICS), run_calibrate),
    "workspace": JobKind("workspace", WORKSPACE_PARAMETERS, WORKSPACE_METRICS, tuple(WORKSPACE_METRICS), run_workspace),
    "build": JobKind("build", BUILD_PARAMETERS, BUILD_METRICS, tuple(BUILD_METRICS), run_build),
}
"""The built-in job kinds by name."""


def job_kind(job: str, folder: str = ".") -> JobKind:
    """The kind named ``job``, or a user's function (``module:function``, ``file.py:function``)."""
    if job in BUILT_IN:
        return BUILT_IN[job]
    if ":" not in job:
        raise ExperimentError(f"field 'job': {job!r} is not a kind ({', '.join(BUILT_IN)}) nor module:function")
    _user_function(job, folder)  # fails now, with its reason, rather than in every run
    return _callable_kind(job, folder)
