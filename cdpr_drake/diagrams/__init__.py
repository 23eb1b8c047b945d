"""Diagram builders: the station (the robot), the controllers, the reference and the assembled loop."""

from cdpr_drake.diagrams import loop
from cdpr_drake.diagrams.controllers import CONTROLLER_INPUTS, make_cable_controller
from cdpr_drake.diagrams.loop import (
    OUTPUT_PORTS,
    REFERENCE_OUTPUTS,
    SUBSYSTEMS,
    CdprLoop,
    LoopOptions,
    build_diagram,
    build_teleop_diagram,
    make_reference,
    make_simulator,
)
from cdpr_drake.diagrams.simulation import SimulationLog, run, simulate
from cdpr_drake.diagrams.station import STATION_INPUTS, STATION_OUTPUTS, STATION_SUBSYSTEMS, make_station

__all__ = [
    "CONTROLLER_INPUTS",
    "OUTPUT_PORTS",
    "REFERENCE_OUTPUTS",
    "STATION_INPUTS",
    "STATION_OUTPUTS",
    "STATION_SUBSYSTEMS",
    "SUBSYSTEMS",
    "CdprLoop",
    "LoopOptions",
    "SimulationLog",
    "build_diagram",
    "build_teleop_diagram",
    "make_cable_controller",
    "make_reference",
    "make_simulator",
    "make_station",
    "run",
    "simulate",
]


def __getattr__(name: str):
    """An earlier release's name (``CdprStation``): :data:`cdpr_drake.diagrams.loop.RENAMED`, with a warning."""
    return loop.renamed(name, __name__)
