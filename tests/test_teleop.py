"""Teleoperation: the simulated robot follows Meshcat's pose sliders and refuses infeasible targets."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams

from cdpr_drake import CableRobot
from cdpr_drake.diagrams.simulation import _poses_from_states, make_simulator
from cdpr_drake.diagrams.teleop import build_teleop_diagram

SEED = CableRobot.preset("seed")


def _pose(parts, context):
    plant = parts.plant
    return _poses_from_states(plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(context))[None])[0]


def test_platform_follows_the_sliders_and_holds_at_an_infeasible_target():
    params = MeshcatParams()
    params.host = "localhost"
    meshcat = Meshcat(params)
    parts = build_teleop_diagram(SEED, meshcat)
    simulator = make_simulator(parts)
    context = simulator.get_mutable_context()
    meshcat.SetSliderValue("x", 0.05)
    meshcat.SetSliderValue("z", 0.17)
    simulator.AdvanceTo(3.0)
    np.testing.assert_allclose(_pose(parts, context)[:3], [0.05, 0.0, 0.17], atol=2e-4)
    command = parts.systems["teleop"]
    assert command.warnings == []
    meshcat.SetSliderValue("z", 0.295)  # above what the cables can hold against gravity
    simulator.AdvanceTo(4.0)
    assert len(command.warnings) == 1 and command.warnings[0][1][2] == 0.295
    np.testing.assert_allclose(_pose(parts, context)[:3], [0.05, 0.0, 0.17], atol=2e-4)
