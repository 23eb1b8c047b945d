"""Teleoperation: the simulated robot follows Meshcat's pose sliders and refuses infeasible targets."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from cdpr_drake import CableRobot
from cdpr_drake.diagrams import build_teleop_diagram, make_simulator

SEED = CableRobot.preset("seed")


def test_platform_follows_the_sliders_and_holds_at_an_infeasible_target():
    params = MeshcatParams()
    params.host = "localhost"
    meshcat = Meshcat(params)
    station = build_teleop_diagram(SEED, meshcat)
    simulator = make_simulator(station)
    context = simulator.get_mutable_context()
    pose, refusals = station.output_port("platform_pose"), station.output_port("teleop_refusals")
    meshcat.SetSliderValue("x", 0.05)
    meshcat.SetSliderValue("z", 0.17)
    simulator.AdvanceTo(3.0)
    np.testing.assert_allclose(pose.Eval(context)[:3], [0.05, 0.0, 0.17], atol=2e-4)
    assert refusals.Eval(context)[0] == 0
    meshcat.SetSliderValue("z", 0.295)  # above what the cables can hold against gravity
    simulator.AdvanceTo(4.0)
    refused = refusals.Eval(context)
    assert refused[0] == 1 and refused[2 + 2] == 0.295 and 3.0 <= refused[1] <= 3.01
    np.testing.assert_allclose(pose.Eval(context)[:3], [0.05, 0.0, 0.17], atol=2e-4)


def test_teleoperation_refuses_a_precomputed_ik():
    from cdpr_drake.settings.simulation import ConfigError, SimulationConfig

    params = MeshcatParams()
    params.port = 0
    with pytest.raises(ConfigError, match="teleoperation has none"):
        build_teleop_diagram(CableRobot.preset("seed"), Meshcat(params), SimulationConfig(ik="precomputed"))
