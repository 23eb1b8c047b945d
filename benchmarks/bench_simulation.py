"""Simulation benchmark: real-time factor, cable-force cost, tracking, integrators, loop margin.

Run: .venv/bin/python benchmarks/bench_simulation.py
The seed robot on the default point-to-point move (task-space quintic line,
docs/simulation.md), with the realistic plant (EA +10%, Coulomb friction,
4096-count encoders, 1 kHz control through a zero-order hold).
"""

from __future__ import annotations

import time

import numpy as np

from cdpr_drake import CableRobot
from cdpr_drake.cable_model import CableParameters, cable_forces
from cdpr_drake.diagrams import build_diagram, run
from cdpr_drake.diagrams.stability import loop_stability
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.sim_config import SimulationConfig
from cdpr_drake.trajectory import default_trajectory


def cable_force_us(robot: CableRobot, repeats: int = 20000) -> tuple[float, float]:
    """Median us of one kernel call, and of the LeafSystem's output evaluation."""
    from cdpr_drake.systems import CableForceSystem

    L_ref = inverse_kinematics(robot, robot.home_pose)
    params = CableParameters.from_robot(robot, L_ref)
    x = np.zeros(2 * (6 + robot.n_cables) + 1)
    x[0], x[6] = 1.0, 0.15
    x[7 : 7 + robot.n_cables] = -0.001
    tensions, gen = np.empty(robot.n_cables), np.empty(6 + robot.n_cables)
    p = params
    args = (p.U, p.S, p.radii, p.axes, p.L_ref, p.rho, p.EA, p.damping, p.coulomb, p.omega_eps, p.intact)
    cable_forces(x, *args, tensions, gen)
    t0 = time.perf_counter()
    for _ in range(repeats):
        cable_forces(x, *args, tensions, gen)
    kernel = (time.perf_counter() - t0) / repeats * 1e6
    system = CableForceSystem(params)
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, x)
    port = system.GetOutputPort("generalized_force")
    samples = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats // 5):
            context.SetTime(context.get_time() + 1e-3)  # invalidate the cache each call
            port.Eval(context)
        samples.append((time.perf_counter() - t0) / (repeats // 5) * 1e6)
    return kernel, float(np.median(samples))


def run_once(robot, traj, config):
    parts = build_diagram(robot, traj, config)
    return run(parts).metrics


def main() -> None:
    robot = CableRobot.preset("seed")
    traj = default_trajectory(robot)
    kernel, system = cable_force_us(robot)
    print(f"cable forces: {kernel:.2f} us per kernel call, {system:.1f} us per LeafSystem output evaluation")
    run_once(robot, traj, SimulationConfig())  # compile and warm up
    print(f"\n{'configuration':<44}{'RTF':>6}{'rms mm':>9}{'max mm':>9}{'slack':>7}{'T min..max N':>16}")
    configs = [
        ("default: semi-explicit Euler 1 ms, PID + ff", SimulationConfig(), 3),
        ("PID only (no feed-forward)", SimulationConfig(feedforward=False), 1),
        ("ideal plant (exact EA, no friction, exact enc.)", SimulationConfig.ideal(), 1),
        ("semi-explicit Euler 0.25 ms", SimulationConfig(time_step=2.5e-4), 1),
        ("RK3, error-controlled (1e-4)", SimulationConfig(integrator="runge_kutta3"), 1),
    ]
    for name, config, repeats in configs:
        results = [run_once(robot, traj, config) for _ in range(repeats)]
        rtf = float(np.median([m["realtime_factor"] for m in results]))
        m = results[0]
        print(
            f"{name:<44}{rtf:6.1f}{m['rms_position_error_m'] * 1e3:9.3f}{m['max_position_error_m'] * 1e3:9.3f}"
            f"{m['slack_events']:7d}{m['min_tension_n']:8.2f}..{m['max_tension_n']:.2f}"
        )
    print("(RTF of the default is the median of 3 runs; the others one run each)")
    s = loop_stability(robot)
    print(
        f"\nsampled loop at home: spectral radius {s.spectral_radius:.5f}, gain margin {s.gain_margin:.2f} "
        f"({s.gain_margin_db:.1f} dB), least damped mode {s.dominant_hz:.1f} Hz (damping {s.dominant_damping:.3f})"
    )
    print(f"open-loop plant modes (Hz): {', '.join(f'{f:g}' for f in s.open_loop_hz[s.open_loop_hz > 0.5])}")


if __name__ == "__main__":
    main()
