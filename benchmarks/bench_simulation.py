"""Simulation benchmark: real-time factor against a yardstick and the code before, per-part profile, tracking.

Run: .venv/bin/python benchmarks/bench_simulation.py [--runs 5] [--before REV] [--building-runs 2]
The seed robot on the default point-to-point move (task-space quintic line,
docs/simulation.md), with the realistic plant (EA +10%, Coulomb friction,
encoders of encoders.counts: auto, 1 kHz control, torques latched by the winches).

The machines are shared and noisy: every figure is a median of runs alternated
with the others, so that the load falls on all alike. Printed:

* the yardstick (the plant and one Python callback for every cable force at 1 ms,
  nothing else), the floor (the yardstick and one no-op Python LeafSystem updated
  every step: the cost of a second crossing), and the station's ratios to the
  yardstick: the default loop (the IK LeafSystem in it) without drawing and with
  drawing and recording, and the precomputed option (settings ``ik: precomputed``);
* the station beside the code of git revision ``--before`` (default: the commit
  before the lean station), each run a separate process, alternated, in CPU
  time: the default loop, drawing and recording, and the building station on the
  first 20 bricks of examples/plan_house_full.yaml with drawing;
* the per-part profile of a step, and the tracking of other configurations.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from cdpr_drake import CableRobot
from cdpr_drake.cables.winch_law import WinchModel, cable_tensions
from cdpr_drake.diagrams import LoopOptions, build_diagram, make_simulator, run
from cdpr_drake.diagrams.plant import add_cdpr_plant
from cdpr_drake.diagrams.stability import loop_stability
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.settings.simulation import SimulationConfig, default_settings
from cdpr_drake.views.meshcat_scene import make_meshcat


class _LeanCables(LeafSystem):
    """The yardstick's one Python callback: every cable's force on the platform, spools held still."""

    def __init__(self, model: WinchModel) -> None:
        super().__init__()
        self._model = model
        self._spools = np.zeros(2 * model.n)
        self._ones = np.ones(model.n)
        self._state = self.DeclareVectorInputPort("plant_state", 13)
        self.DeclareVectorOutputPort("force", 6, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        tensions = np.empty(self._model.n)
        cable_tensions(
            self._model, self._state.Eval(context), self._spools, self._ones, tensions, output.get_mutable_value()
        )


class _NoOp(LeafSystem):
    """The floor's second crossing: a Python discrete update every step that does nothing."""

    def __init__(self) -> None:
        super().__init__()
        self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(1e-3, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        pass


def lean_rtf(robot: CableRobot, seconds: float = 3.0, floor: bool = False) -> tuple[float, float]:
    """RTF of the plant with one Python cable-force callback at 1 ms (semi-explicit Euler): the yardstick
    (as defined by issue 25; with ``floor``, plus a no-op Python update every step). (wall RTF, CPU RTF)."""
    builder = DiagramBuilder()
    parts = add_cdpr_plant(builder, robot)
    model = WinchModel.from_robot(robot, inverse_kinematics(robot, robot.home_pose) - 1e-4)
    cables = builder.AddSystem(_LeanCables(model))
    builder.Connect(parts.plant.get_state_output_port(), cables.get_input_port())
    builder.Connect(cables.get_output_port(), parts.plant.get_applied_generalized_force_input_port())
    if floor:
        builder.AddSystem(_NoOp())
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme="semi_explicit_euler", max_step_size=1e-3, use_error_control=False),
        simulator,
    )
    simulator.Initialize()
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(seconds)
    return seconds / (time.perf_counter() - t0), seconds / (time.process_time() - c0)


def profile(robot: CableRobot, traj, config: SimulationConfig | None = None) -> list[tuple[str, float]]:
    """Wall time per 1 ms step (us) of each part of the station, from cProfile (its overhead included)."""
    station = build_diagram(robot, traj, config)
    simulator = make_simulator(station)
    simulator.Initialize()
    t_end = traj.end_time() + 0.5
    profiler = cProfile.Profile()
    t0 = time.perf_counter()
    profiler.enable()
    simulator.AdvanceTo(t_end)
    profiler.disable()
    wall = time.perf_counter() - t0
    steps = t_end / 1e-3
    stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]

    def cumulative(file_part: str, function: str) -> float:
        return sum(v[3] for k, v in stats.items() if file_part in k[0] and k[2] == function)

    parts = [
        ("winches (one compiled tick; its latch pulls the controller)", cumulative("systems/winches.py", "_update")),
        ("ik (one compiled call a tick)", cumulative("systems/ik.py", "_calc_spool")),
        ("estimator (FK at 100 Hz)", cumulative("systems/estimator.py", "_update")),
    ]
    # The winches' update evaluates the controller (its latch), which evaluates the IK: count each part once.
    parts[0] = (parts[0][0], parts[0][1] - parts[1][1])
    python = sum(p[1] for p in parts)
    rows = [(name, 1e6 * t / steps) for name, t in parts]
    rows.append(("Drake (plant, PID, sources, loggers, events, cache invalidation)", 1e6 * (wall - python) / steps))
    rows.append(("total (profiled)", 1e6 * wall / steps))
    return rows


def rtf(robot: CableRobot, traj, config: SimulationConfig | None = None, recording: bool = False) -> dict:
    """The run's metrics, with ``cpu_realtime_factor``: simulated seconds per CPU second of the run."""
    meshcat = make_meshcat() if recording else None
    station = build_diagram(robot, traj, config, LoopOptions(meshcat=meshcat, record=recording))
    c0 = time.process_time()
    m = run(station).metrics
    m["cpu_realtime_factor"] = m["sim_seconds"] / (time.process_time() - c0)
    return m


_CHILD = r"""
import json, sys, time
from cdpr_drake import CableRobot
from cdpr_drake.diagrams import build_diagram, run
from cdpr_drake.planning.trajectories import default_trajectory

mode = sys.argv[1]
if mode == "building":
    import os
    from cdpr_drake.construction import load_plan
    from cdpr_drake.construction.sequence import plan_build
    from cdpr_drake.diagrams.construction import simulate_build
    from cdpr_drake.settings.simulation import default_settings
    from cdpr_drake.views.meshcat_scene import make_meshcat
    robot = CableRobot.preset("building")
    sequence = plan_build(robot, load_plan(os.path.join("examples", "plan_house_full.yaml")))
    t_end = float(sequence.release_times[19]) + 1.0
    simulate_build(robot, sequence, default_settings(robot, build=True), t_final=2.0)  # compile and warm up
    c0 = time.process_time()
    config = default_settings(robot, build=True)
    result = simulate_build(robot, sequence, config, meshcat=make_meshcat(), record=True, t_final=t_end)
    cpu = time.process_time() - c0
    print(json.dumps({"sim_per_cpu": t_end / cpu, "wall": result.wall_seconds}))
    raise SystemExit
robot = CableRobot.preset("seed")
traj = default_trajectory(robot)
config = None
if mode == "precomputed":
    from cdpr_drake.settings.simulation import default_settings
    config = default_settings(robot).replace(ik="precomputed")  # the seed's shipped 1 kHz, as the default run
meshcat = None
if mode == "drawing":
    from cdpr_drake.views.meshcat_scene import make_meshcat
    meshcat = make_meshcat()
run(build_diagram(robot, traj, config))  # compile and warm up
out = []
for _ in range(int(sys.argv[2])):
    station = build_diagram(robot, traj, config, meshcat=meshcat, record=meshcat is not None)
    c0 = time.process_time()
    m = run(station).metrics
    out.append({"sim_per_cpu": m["sim_seconds"] / (time.process_time() - c0), "rms": m["rms_position_error_m"],
                "max": m["max_position_error_m"]})
print(json.dumps(out))
"""


def _child(tree: str, mode: str, runs: int = 1) -> list[dict] | dict:
    """One process of the package in ``tree`` measuring ``mode`` (see _CHILD); its JSON line."""
    env = {**os.environ, "PYTHONPATH": tree}
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, mode, str(runs)], cwd=tree, env=env, capture_output=True, text=True, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def side_by_side(before: str, runs: int, building_runs: int) -> None:
    """The station beside the code of revision ``before`` (a temporary git worktree), separate processes
    alternated, CPU time; medians."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as folder:
        tree = os.path.join(folder, "before")
        subprocess.run(["git", "-C", here, "worktree", "add", "--detach", "-q", tree, before], check=True)
        try:
            rows = []
            modes = (("default", "default", runs), ("drawing", "drawing", runs), ("precomputed", "default", runs))
            for mode, old_mode, count in (*modes, ("building", "building", building_runs)):
                old: list[float] = []
                new: list[float] = []
                for _ in range(count):  # three runs in each seed process, one building run
                    for side, tree_, mode_ in ((old, tree, old_mode), (new, here, mode)):
                        done = _child(tree_, mode_, 3)
                        side.extend(r["sim_per_cpu"] for r in (done if isinstance(done, list) else [done]))
                rows.append((mode, float(np.median(old)), float(np.median(new)), len(new)))
        finally:
            subprocess.run(["git", "-C", here, "worktree", "remove", "--force", tree], check=False)
    print(f"\nagainst {before} (separate processes, alternated, simulated s per CPU s, medians)")
    print(f"{'run':<58}{'before':>8}{'now':>8}{'ratio':>7}")
    names = {
        "default": "default loop, no drawing (the IK in it) [>= 2x]",
        "drawing": "default loop, drawing + recording",
        "precomputed": "ik: precomputed (before: the default loop) [>= 3x]",
        "building": "building station, first 20 bricks, drawing [>= 2x]",
    }
    for mode, old, new, count in rows:
        print(f"{names[mode] + f' ({count} each)':<58}{old:8.1f}{new:8.1f}{new / old:7.2f}")


def building_costs(seconds: float = 60.0) -> None:
    """The building station's setup and step on the first ``seconds`` of examples/plan_house_full.yaml (no
    drawing): the plan's window built (its feed-forward, the reference), then CPU per cable step."""
    from cdpr_drake.construction import load_plan
    from cdpr_drake.construction.sequence import plan_build
    from cdpr_drake.settings.simulation import default_settings

    robot = CableRobot.preset("building")
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sequence = plan_build(robot, load_plan(os.path.join(here, "examples", "plan_house_full.yaml")))
    config = default_settings(robot, build=True)
    rows = []
    warm = dict(space="task", payload_mass=sequence.payload, tool_length=sequence.settings.tool_length, t_final=1.0)
    make_simulator(build_diagram(robot, sequence.trajectory, config, **warm)).AdvanceTo(0.1)  # compile, load caches
    for window in (seconds, None):
        c0 = time.process_time()
        station = build_diagram(
            robot,
            sequence.trajectory,
            config,
            LoopOptions(payload_mass=sequence.payload, tool_length=sequence.settings.tool_length),
            space="task",
            t_final=window,
        )
        setup = time.process_time() - c0
        simulator = make_simulator(station)
        simulator.Initialize()
        c0 = time.process_time()
        simulator.AdvanceTo(seconds)
        step = (time.process_time() - c0) / (seconds / station.config.number("time_step"))
        rows.append((window, setup, step, station.config.number("time_step")))
    print(f"\nbuilding station (catenary cables, payloads), the first {seconds:g} s of the full house, CPU")
    print(f"{'plan built for':<40}{'setup s':>9}{'us / cable step':>17}{'RTF':>7}")
    whole = f"the whole plan ({sequence.trajectory.end_time():.0f} s)"
    for window, setup, step, h in rows:
        name = f"a run to {window:g} s (t_final)" if window else whole
        print(f"{name:<40}{setup:9.1f}{1e6 * step:17.1f}{h / step:7.1f}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=5, help="runs of each (median)")
    parser.add_argument("--before", default="7aa5987", help="git revision to compare with (the code before issue 37)")
    parser.add_argument("--building-runs", type=int, default=2, help="building-station runs of each, before and now")
    parser.add_argument("--no-before", action="store_true", help="skip the comparison with --before")
    args = parser.parse_args()
    robot = CableRobot.preset("seed")
    traj = default_trajectory(robot)
    seed = default_settings(robot)  # the seed's shipped settings (its 1 kHz): every variant below is laid over them
    precomputed = seed.replace(ik="precomputed")
    rtf(robot, traj)  # compile and warm up
    rtf(robot, traj, precomputed)
    lean_rtf(robot)
    lean, floor, plain, recorded, pre = [], [], [], [], []
    for _ in range(args.runs):  # interleaved, so that the machine's load falls on all alike
        lean.append(lean_rtf(robot))
        floor.append(lean_rtf(robot, floor=True))
        plain.append(rtf(robot, traj))
        recorded.append(rtf(robot, traj, recording=True))
        pre.append(rtf(robot, traj, precomputed))

    def median(rows, key=None) -> float:
        return float(np.median([r[1] if key is None else r[key] for r in rows]))

    yard, low = median(lean), median(floor)
    cpu = {name: median(rows, "cpu_realtime_factor") for name, rows in (("plain", plain), ("recorded", recorded),
                                                                        ("pre", pre))}  # fmt: skip
    print(f"CPU-time real-time factors, medians of {args.runs} alternated runs")
    print(f"{'run':<58}{'RTF':>7}{'/ yardstick':>13}")
    for name, value, target in (
        ("yardstick (plant + one Python cable callback, 1 ms)", yard, ""),
        ("floor (the yardstick + one no-op Python update a step)", low, ""),
        ("default loop, no drawing (the IK in it)", cpu["plain"], "[>= 0.45]"),
        ("default loop, drawing + recording", cpu["recorded"], "[>= 0.35]"),
        ("precomputed IK (ik: precomputed), no drawing", cpu["pre"], "[>= 0.6]"),
    ):
        print(f"{name:<58}{value:7.1f}{value / yard:13.2f}  {target}")
    share = 1.0 - cpu["recorded"] / cpu["plain"]
    print(f"recording's share of the recorded run: {100 * share:.0f}%")
    same = all(
        abs(a["rms_position_error_m"] - b["rms_position_error_m"]) <= 1e-12 * max(1.0, a["rms_position_error_m"])
        for a, b in zip(plain, pre, strict=True)
    )
    print(
        f"precomputed against online: the same tracking ({'to 1e-12' if same else 'DIFFERENT'}): "
        f"{1e3 * pre[0]['rms_position_error_m']:.4f} mm RMS, {1e3 * pre[0]['max_position_error_m']:.4f} mm max"
    )

    print(f"\n{'part, per 1 ms step (default loop)':<68}{'us':>8}")
    for name, us in profile(robot, traj):
        print(f"{name:<68}{us:8.1f}")
    print(f"{'part, per 1 ms step (ik: precomputed)':<68}{'us':>8}")
    for name, us in profile(robot, traj, precomputed):
        print(f"{name:<68}{us:8.1f}")
    building_costs()
    if not args.no_before:
        side_by_side(args.before, args.runs, args.building_runs)
    print(f"\n{'configuration':<48}{'RTF':>6}{'rms mm':>9}{'max mm':>9}{'slack':>7}{'T min..max N':>16}")
    configs = [
        ("default: semi-explicit Euler 1 ms, PID + ff", None),
        ("PID only (no feed-forward)", seed.replace(feedforward=False)),
        (
            "ideal plant (exact EA, no friction, exact enc.)",
            seed.replace(plant={"ea_error": 0.0, "coulomb_friction": False}, encoders={"counts": 0}),
        ),
        ("encoder noise 1 mrad RMS", seed.replace(encoders={"noise": 1e-3})),
        ("cable step 0.25 ms", seed.replace(time_step=2.5e-4)),
    ]
    for name, config in configs:
        m = plain[0] if config is None else rtf(robot, traj, config)
        speed = cpu["plain"] if config is None else m["cpu_realtime_factor"]
        print(
            f"{name:<48}{speed:6.1f}{m['rms_position_error_m'] * 1e3:9.3f}{m['max_position_error_m'] * 1e3:9.3f}"
            f"{m['slack_events']:7d}{m['min_tension_n']:8.2f}..{m['max_tension_n']:.2f}"
        )
    print("(RTF in CPU time; the default's is the median above, the others one run each)")
    s = loop_stability(robot)
    print(
        f"\nsampled loop at home: spectral radius {s.spectral_radius:.5f}, gain margin {s.gain_margin:.2f} "
        f"({s.gain_margin_db:.1f} dB), least damped mode {s.dominant_hz:.1f} Hz (damping {s.dominant_damping:.3f})"
    )
    print(f"open-loop plant modes (Hz): {', '.join(f'{f:g}' for f in s.open_loop_hz[s.open_loop_hz > 0.5])}")


if __name__ == "__main__":
    main()
