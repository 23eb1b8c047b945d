"""Diagram builders: the cable robot as a Drake station, wired from cdpr_drake.systems and Drake's own systems."""

from cdpr_drake.diagrams.simulation import SimulationLog, run, simulate
from cdpr_drake.diagrams.station import (
    OUTPUT_PORTS,
    SUBSYSTEMS,
    CdprStation,
    build_diagram,
    build_teleop_diagram,
    make_simulator,
)

__all__ = [
    "OUTPUT_PORTS",
    "SUBSYSTEMS",
    "CdprStation",
    "SimulationLog",
    "build_diagram",
    "build_teleop_diagram",
    "make_simulator",
    "run",
    "simulate",
]
