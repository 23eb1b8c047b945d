"""SDFormat export: Drake's Parser loads the robot with its masses, inertias and spool joints."""

from __future__ import annotations

from numpy.testing import assert_allclose
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from cdpr_drake import CableRobot
from cdpr_drake.cli import main
from cdpr_drake.model.sdformat import robot_to_sdformat


def test_parser_loads_the_exported_robot():
    robot = CableRobot.preset("seed").replace(p_PoPcm_P=[0.0, 0.0, -0.005])
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(robot_to_sdformat(robot), "sdf")
    plant.Finalize()
    platform = plant.GetBodyByName("platform")
    context = plant.CreateDefaultContext()
    assert_allclose(platform.get_mass(context), robot.mass)
    inertia = platform.CalcSpatialInertiaInBodyFrame(context)
    assert_allclose(inertia.get_com(), robot.p_PoPcm_P, atol=1e-12)
    central = inertia.Shift(inertia.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    assert_allclose(central, robot.I_PPcm_P, atol=1e-12)
    joints = [plant.GetJointByName(f"spool_joint_{c}") for c in robot.cable_names]
    assert all(j.type_name() == "revolute" for j in joints)
    assert_allclose([j.default_damping() for j in joints], robot.spool_viscous_friction)
    assert plant.num_velocities() == 6 + robot.n_cables  # the free platform and the spools


def test_cli_export_writes_the_file(tmp_path):
    out = tmp_path / "seed.sdf"
    assert main(["export", "--robot", "seed", "--out", str(out)]) == 0
    assert out.read_text().count("<joint") == 9  # the ground weld and 8 spool joints
