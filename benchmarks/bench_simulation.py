"""Simulation benchmark: real-time factor, recording cost, per-part profile, tracking, integrators, loop margin.

Run: .venv/bin/python benchmarks/bench_simulation.py [--runs 5]
The seed robot on the default point-to-point move (task-space quintic line,
docs/simulation.md), with the realistic plant (EA +10%, Coulomb friction,
4096-count encoders, 1 kHz control, torques latched by the winches).

Targets (issue 25): the station's RTF at least 0.6 of the yardstick's without
drawing and 0.45 with drawing and recording, the yardstick a lean Drake model
measured in the same run, interleaved with the station's runs (the plant and
one Python callback for all cable forces, no controller: what Drake allows with
Python in the loop). The machines are shared and noisy: every figure is a
median. (Issue 15's absolute targets, RTF >= 40 and >= 20, are printed too.)
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from cdpr_drake import CableRobot
from cdpr_drake.cables.winch_law import WinchModel, cable_tensions
from cdpr_drake.diagrams import build_diagram, make_simulator, run
from cdpr_drake.diagrams.plant import add_cdpr_plant
from cdpr_drake.diagrams.stability import loop_stability
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.settings.simulation import SimulationConfig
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


def lean_rtf(robot: CableRobot, seconds: float = 3.0) -> tuple[float, float]:
    """RTF of the plant with one Python cable-force callback at 1 ms (semi-explicit Euler): the yardstick.
    (wall-clock RTF, CPU-time RTF)."""
    builder = DiagramBuilder()
    parts = add_cdpr_plant(builder, robot)
    model = WinchModel.from_robot(robot, inverse_kinematics(robot, robot.home_pose) - 1e-4)
    cables = builder.AddSystem(_LeanCables(model))
    builder.Connect(parts.plant.get_state_output_port(), cables.get_input_port())
    builder.Connect(cables.get_output_port(), parts.plant.get_applied_generalized_force_input_port())
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme="semi_explicit_euler", max_step_size=1e-3, use_error_control=False),
        simulator,
    )
    simulator.Initialize()
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(seconds)
    return seconds / (time.perf_counter() - t0), seconds / (time.process_time() - c0)


def profile(robot: CableRobot, traj) -> list[tuple[str, float]]:
    """Wall time per 1 ms step (us) of each part of the default station, from cProfile (its overhead included)."""
    station = build_diagram(robot, traj)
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
        (
            "winches (cables, spools, encoders); its latch pulls the controller",
            cumulative("systems/winches.py", "_update"),
        ),
        ("ik (Python + kernel)", cumulative("systems/ik.py", "_calc_spool")),
        ("estimator (FK at 100 Hz)", cumulative("systems/estimator.py", "_update")),
    ]
    # The winches' update evaluates the controller (its latch), which evaluates the IK: count each part once.
    parts[0] = (parts[0][0], parts[0][1] - parts[1][1])
    python = sum(p[1] for p in parts)
    rows = [(name, 1e6 * t / steps) for name, t in parts]
    rows.append(("Drake (plant, PID AffineSystem, sources, loggers, events, caches)", 1e6 * (wall - python) / steps))
    rows.append(("total (profiled)", 1e6 * wall / steps))
    return rows


def rtf(robot: CableRobot, traj, config: SimulationConfig | None = None, recording: bool = False) -> dict:
    """The run's metrics, with ``cpu_realtime_factor``: simulated seconds per CPU second of the run."""
    meshcat = make_meshcat() if recording else None
    station = build_diagram(robot, traj, config, meshcat=meshcat, record=recording)
    c0 = time.process_time()
    m = run(station).metrics
    m["cpu_realtime_factor"] = m["sim_seconds"] / (time.process_time() - c0)
    return m


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=5, help="runs of the default (median)")
    args = parser.parse_args()
    robot = CableRobot.preset("seed")
    traj = default_trajectory(robot)
    rtf(robot, traj)  # compile and warm up
    lean_rtf(robot)
    lean, plain, recorded = [], [], []
    for _ in range(args.runs):  # interleaved, so that the machine's load falls on all three alike
        lean.append(lean_rtf(robot))
        plain.append(rtf(robot, traj))
        recorded.append(rtf(robot, traj, recording=True))
    yardstick = float(np.median([w for w, _ in lean]))
    rtf_plain = float(np.median([m["realtime_factor"] for m in plain]))
    rtf_recorded = float(np.median([m["realtime_factor"] for m in recorded]))
    cpu_yardstick = float(np.median([c for _, c in lean]))
    cpu_plain = float(np.median([m["cpu_realtime_factor"] for m in plain]))
    cpu_recorded = float(np.median([m["cpu_realtime_factor"] for m in recorded]))
    share = 1.0 - rtf_recorded / rtf_plain
    print(f"yardstick (plant + one Python cable callback, 1 ms): RTF {yardstick:.1f} (median of {args.runs})")
    print(f"default station, no drawing:          RTF {rtf_plain:.1f}  (median of {args.runs}; issue 15: >= 40)")
    print(f"default station, drawing + recording: RTF {rtf_recorded:.1f}  (median of {args.runs}; issue 15: >= 20)")
    print(f"recording's share of the recorded run: {100 * share:.0f}%  (target <= 25%)")
    print(f"station / yardstick, no drawing:          {rtf_plain / yardstick:.2f}  (target >= 0.6)")
    print(f"station / yardstick, drawing + recording: {rtf_recorded / yardstick:.2f}  (target >= 0.45)")
    print(
        f"the same in CPU time (less exposed to a shared machine's load): {cpu_plain / cpu_yardstick:.2f} and "
        f"{cpu_recorded / cpu_yardstick:.2f} (yardstick {cpu_yardstick:.1f}, station {cpu_plain:.1f} and "
        f"{cpu_recorded:.1f})"
    )

    print(f"\n{'part, per 1 ms step':<68}{'us':>8}")
    for name, us in profile(robot, traj):
        print(f"{name:<68}{us:8.1f}")

    print(f"\n{'configuration':<48}{'RTF':>6}{'rms mm':>9}{'max mm':>9}{'slack':>7}{'T min..max N':>16}")
    configs = [
        ("default: semi-explicit Euler 1 ms, PID + ff", None),
        ("PID only (no feed-forward)", SimulationConfig(feedforward=False)),
        ("ideal plant (exact EA, no friction, exact enc.)", SimulationConfig.ideal()),
        ("encoder noise 1 mrad RMS", SimulationConfig(encoder_noise=1e-3)),
        ("cable step 0.25 ms", SimulationConfig(time_step=2.5e-4)),
    ]
    for name, config in configs:
        m = plain[0] if config is None else rtf(robot, traj, config)
        speed = rtf_plain if config is None else m["realtime_factor"]
        print(
            f"{name:<48}{speed:6.1f}{m['rms_position_error_m'] * 1e3:9.3f}{m['max_position_error_m'] * 1e3:9.3f}"
            f"{m['slack_events']:7d}{m['min_tension_n']:8.2f}..{m['max_tension_n']:.2f}"
        )
    print("(the default's RTF is the median above; the others one run each)")
    s = loop_stability(robot)
    print(
        f"\nsampled loop at home: spectral radius {s.spectral_radius:.5f}, gain margin {s.gain_margin:.2f} "
        f"({s.gain_margin_db:.1f} dB), least damped mode {s.dominant_hz:.1f} Hz (damping {s.dominant_damping:.3f})"
    )
    print(f"open-loop plant modes (Hz): {', '.join(f'{f:g}' for f in s.open_loop_hz[s.open_loop_hz > 0.5])}")


if __name__ == "__main__":
    main()
