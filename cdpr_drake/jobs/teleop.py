"""The teleoperation job (``cdpr-drake teleop``): Meshcat pose sliders drive the simulated robot, in real time."""

from __future__ import annotations

import time
from dataclasses import dataclass

from cdpr_drake.common import interrupts
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.diagrams.loop import build_teleop_diagram, make_simulator
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.systems.teleop import refusal_message
from cdpr_drake.views.meshcat_scene import make_meshcat

STOP_BUTTON = "Stop teleop"


@dataclass(frozen=True)
class TeleopOutcome:
    sim_seconds: float
    wall_seconds: float
    refused: int  # targets refused as infeasible


def teleop_job(robot: CableRobot, host: str = "localhost", duration: float = 0.0, announce=print) -> TeleopOutcome:
    """Runs until the Stop button, Ctrl-C or ``duration`` s (0: no limit); ``announce`` gets the messages."""
    if not 0.0 <= duration <= 1e6:
        raise ConfigError(f"--duration: expected 0 .. 1e6 s, got {duration:g}")
    meshcat = make_meshcat(host)
    station = build_teleop_diagram(robot, meshcat)
    simulator = make_simulator(station)
    simulator.set_target_realtime_rate(1.0)
    refusals = station.output_port("teleop_refusals")
    meshcat.AddButton(STOP_BUTTON)
    announce(
        f"teleop: open {meshcat.web_url()}; move the sliders (keys Q/E, A/D, S/W, J/L, K/I, U/O); "
        f"press '{STOP_BUTTON}' or Ctrl-C to end"
    )
    simulator.Initialize()
    context = simulator.get_context()
    t_end = duration if duration > 0 else float("inf")
    start = time.perf_counter()
    refused = 0
    try:
        while context.get_time() < t_end and meshcat.GetButtonClicks(STOP_BUTTON) == 0:
            simulator.AdvanceTo(context.get_time() + 0.05)
            last = refusals.Eval(context)
            if last[0] > refused:
                refused = int(last[0])
                announce(refusal_message(last))
    except (KeyboardInterrupt, Exception) as e:
        if not interrupts.caused(e):
            raise
    return TeleopOutcome(context.get_time(), time.perf_counter() - start, refused)
