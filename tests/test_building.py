"""Building scale: the building robot's station with sagging cables, its settings, full-size bricks."""

from __future__ import annotations

import os

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from cdpr_drake import CableRobot
from cdpr_drake.cables.sag import cable_curve, sag_columns_at, sag_forward_kinematics
from cdpr_drake.cables.winch_law import nominal_unstretched_length
from cdpr_drake.construction.checks import plan_and_check
from cdpr_drake.construction.layout import lay_bricks
from cdpr_drake.construction.plan import BRICK_FORMATS, PlanError, load_plan, plan_from_dict
from cdpr_drake.construction.sequence import FULL_SIZE_SETTINGS, plan_build, settings_for
from cdpr_drake.diagrams import build_diagram, run
from cdpr_drake.diagrams.construction import build_report, simulate_build
from cdpr_drake.jobs.simulate import load_settings
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.planning.trajectories import stop_and_go_path
from cdpr_drake.settings.simulation import ConfigError, SimulationConfig, default_settings
from cdpr_drake.statics import tension_distribution

BUILDING = CableRobot.preset("building")
CORNER = np.array([-4.5, -3.5, 0.6, 0.0, 0.0, 0.0])
EXAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")


def _hold(config: SimulationConfig, seconds: float = 6.0):
    traj = stop_and_go_path(np.array([CORNER, CORNER]), np.array([0.0, seconds]))
    station = build_diagram(BUILDING, traj, config)
    log = run(station)
    return log


def test_catenary_plan_on_a_catenary_plant_holds_the_pose():
    config = default_settings("building").replace(
        plant={"ea_error": 0.0, "coulomb_friction": False}, encoders={"counts": 0}
    )
    log = _hold(config)
    assert log.metrics["slack_events"] == 0
    assert log.metrics["max_position_error_m"] < 1e-4


def test_straight_plan_on_a_catenary_plant_settles_where_the_sagging_statics_say():
    """The spools hold the straight plan's lengths; the sagging cables put the platform where
    sag_forward_kinematics puts cables of those lengths: the simulation and the statics agree."""
    config = default_settings("building").replace(
        nominal_cable_model="straight", plant={"ea_error": 0.0, "coulomb_friction": False}, encoders={"counts": 0}
    )
    log = _hold(config, 10.0)
    final = log.actual_pose[-1]
    f = tension_distribution(BUILDING, CORNER, None, "qp", compute_violation=False).tensions
    L0 = nominal_unstretched_length(inverse_kinematics(BUILDING, CORNER), f, BUILDING.cable_EA)
    fk = sag_forward_kinematics(BUILDING, L0, initial_guess=CORNER)
    assert fk.converged
    off = np.linalg.norm(fk.pose[:3] - CORNER[:3])
    assert off > 2e-3  # the sag moves it millimetres
    assert_allclose(final[:3], fk.pose[:3], atol=0.05 * off)


def test_building_settings_are_shipped_and_checked():
    config = default_settings("building")
    assert config.plant.cable_model == "catenary" and config.nominal_cable_model == "catenary"
    assert default_settings("seed") == SimulationConfig(control_period=1e-3)  # the paper's rate, shipped
    with pytest.raises(ConfigError, match="cable_model"):
        SimulationConfig(plant={"cable_model": "rope"})
    assert load_settings(None, "building") == config
    assert default_settings("../data/settings/building") == SimulationConfig()  # a file's name is not a path
    assert default_settings(CableRobot.preset("seed"), build=True).tension_margin == 1.0


def test_catenary_refuses_a_robot_with_pulleys():
    robot = CableRobot.preset("seed").replace(pulley_radii=0.01)
    traj = stop_and_go_path(np.array([robot.home_pose, robot.home_pose]), np.array([0.0, 1.0]))
    with pytest.raises(ConfigError, match="pulleys"):
        build_diagram(robot, traj, SimulationConfig(plant={"cable_model": "catenary"}))


def test_presets_from_caspr_and_the_building_robot_load():
    cogiro = CableRobot.preset("cogiro")
    assert cogiro.n_cables == 8 and cogiro.mass == pytest.approx(91.058)
    assert BUILDING.cable_weight.min() > 0 and np.ptp(BUILDING.frame_anchors[:, 0]) == pytest.approx(16.0)
    again = CableRobot.from_dict(yaml.safe_load(BUILDING.to_yaml()))
    assert_allclose(again.cable_weight, BUILDING.cable_weight)


def test_a_plan_names_a_standard_brick_format():
    plan = load_plan(os.path.join(EXAMPLES, "plan_house_full.yaml"))
    assert plan.brick.length == BRICK_FORMATS["NF"]["length"] and plan.brick.mass == BRICK_FORMATS["NF"]["mass"]
    assert settings_for(plan) == FULL_SIZE_SETTINGS
    with pytest.raises(PlanError, match="unknown format"):
        plan_from_dict({"brick": "XXL", "mortar_joint": 0.01, "walls": [{"points": [[0, 0], [1, 0]]}]})


def test_full_house_plan_is_several_hundred_bricks_in_stretcher_bond():
    plan = load_plan(os.path.join(EXAMPLES, "plan_house_full.yaml"))
    courses = lay_bricks(plan)
    counts = [len(c.bricks) for c in courses]
    assert len(courses) == 2 and sum(counts) > 300
    assert len(plan.walls) >= 3 and len(plan.walls[0].openings) == 2


def test_a_sagging_cables_curve_runs_from_its_frame_anchor_to_the_platform_below_its_chord():
    pose = CORNER
    tension = 150.0
    points = cable_curve(BUILDING, pose, 4, tension, 24)  # the far pylon's low exit: a 17 m cable
    U, B = BUILDING.frame_anchors[4], pose[:3] + BUILDING.platform_anchors[4]
    assert_allclose(points[0], U, atol=1e-9)
    assert_allclose(points[-1], B, atol=1e-6)
    chord = (B - U) / np.linalg.norm(B - U)
    below = [np.linalg.norm(np.cross(p - U, chord)) for p in points]
    sag = sag_columns_at(BUILDING, pose, np.full(BUILDING.n_cables, tension)).sag[0, 4]
    assert 0.1 < sag and max(below) == pytest.approx(sag, rel=0.01)  # 24 pieces resolve the sag to 1 %


def test_a_full_size_wall_is_planned_and_checked_with_sagging_cables():
    plan = plan_from_dict(
        {"name": "wall", "brick": "NF", "mortar_joint": 0.01, "supply": [0.5, 1.5],
         "walls": [{"points": [[-1.0, -2.0], [1.0, -2.0]]}]}
    )  # fmt: skip
    sequence, check = plan_and_check(BUILDING, plan, cable_model="catenary")
    assert check.ok and check.report.settings["cable_model"] == "catenary"
    assert sequence.settings == FULL_SIZE_SETTINGS and len(sequence.bricks) == 17  # two courses of a 2 m wall
    assert check.report.max_sag > 0.05 and check.cable_hits == 0
    assert check.min_tension >= BUILDING.f_min.min() - 1e-6


@pytest.mark.slow
def test_a_full_size_wall_timed_optimally_lays_its_first_bricks_within_targets():
    """Issue 30: the building robot's optimal timing in the catenary station (the first three bricks)."""
    plan = plan_from_dict(
        {"name": "wall", "brick": "NF", "mortar_joint": 0.01, "supply": [0.5, 1.5],
         "walls": [{"points": [[-1.0, -2.0], [1.0, -2.0]]}]}
    )  # fmt: skip
    sequence = plan_build(BUILDING, plan)
    assert sequence.duration < 0.75 * plan_build(BUILDING, plan, timing="hand").duration
    result = simulate_build(
        BUILDING, sequence, default_settings(BUILDING, build=True), t_final=float(sequence.release_times[2]) + 0.5
    )
    report = build_report(result)
    assert report["bricks_placed"] == 3 and report["placement_error_max_m"] <= 1e-3
    assert report["slack_events"] == 0
    assert BUILDING.f_min.min() <= report["min_tension_n"] and report["max_tension_n"] <= BUILDING.f_max.max()
