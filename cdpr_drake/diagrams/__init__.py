"""Diagram builders: the cable robot wired from cdpr_drake.systems and Drake's own systems."""

from cdpr_drake.diagrams.cdpr_diagram import SUBSYSTEMS, CdprDiagram, build_diagram
from cdpr_drake.diagrams.simulation import SimulationLog, make_simulator, run, simulate

__all__ = ["SUBSYSTEMS", "CdprDiagram", "SimulationLog", "build_diagram", "make_simulator", "run", "simulate"]
