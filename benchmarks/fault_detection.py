"""Fault detection on the seed robot's default move: delay, isolation and the supervisor's stop.

Run: .venv/bin/python benchmarks/fault_detection.py
"""

from __future__ import annotations

from cdpr_drake import CableRobot
from cdpr_drake.diagrams import LoopOptions, build_diagram, run
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.settings.fault_schedule import Fault, FaultSchedule

FAULTS = [
    Fault("cable_break", 0, 1.5),
    Fault("cable_break", 5, 2.5),
    Fault("winch_saturation", 0, 1.5, 0.02),
    Fault("winch_saturation", 2, 1.0, 0.01),
    Fault("encoder_slip", 3, 1.5, 0.1),
    Fault("encoder_slip", 6, 2.0, -0.05),
    Fault("encoder_noise", 5, 1.5, 0.01),
    Fault("encoder_noise", 1, 2.0, 0.005),
]


def main() -> None:
    robot = CableRobot.preset("seed")
    traj = default_trajectory(robot)
    print(f"{'fault':<34}{'delay ms':>9}{'first alarm':>30}{'stop s':>8}{'final mm/s':>11}{'hold ok':>9}")
    for fault in FAULTS:
        m = run(build_diagram(robot, traj, None, LoopOptions(faults=FaultSchedule((fault,))))).metrics
        injected = m["faults_injected"][0]
        first = min(m["faults_detected"], key=lambda d: d["time_s"]) if m["faults_detected"] else None
        label = f"{fault.kind} {robot.cable_names[fault.cable]} @{fault.time:g}s" + (
            f" ({fault.value:g})" if fault.value else ""
        )
        delay = injected["detection_delay_s"]
        print(
            f"{label:<34}{(delay * 1e3 if delay is not None else float('nan')):9.0f}"
            f"{(first['kind'] + ' ' + first['cable']) if first else 'none':>30}"
            f"{m['supervisor_stopped_at_s'] or float('nan'):8.3f}{m['final_state']['speed_mps'] * 1e3:11.2f}"
            f"{str(injected.get('static_hold_feasible', '')):>9}"
        )
    clean = run(build_diagram(robot, traj, None, LoopOptions(faults=FaultSchedule(())))).metrics
    print(f"no fault: {len(clean['faults_detected'])} alarms, RMS error {clean['rms_position_error_m'] * 1e3:.3f} mm")


if __name__ == "__main__":
    main()
