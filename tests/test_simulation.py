"""The Drake simulation: cable forces, the diagram's parts, hanging, free flight, tracking, recording."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr_drake import CableRobot, inverse_kinematics
from cdpr_drake.cables.winch_law import (
    WinchModel,
    evaluate,
    spool_acceleration,
    stretched_length,
    unstretched_length,
)
from cdpr_drake.diagrams import (
    OUTPUT_PORTS,
    STATION_SUBSYSTEMS,
    SUBSYSTEMS,
    LoopOptions,
    build_diagram,
    make_simulator,
    run,
)
from cdpr_drake.diagrams.hardware import INTERFACE_OUTPUTS
from cdpr_drake.diagrams.stability import loop_stability
from cdpr_drake.diagrams.station import STATION_OUTPUTS
from cdpr_drake.planning.trajectories import Waypoint, cable_space_cubic, default_trajectory, task_space_path
from cdpr_drake.settings.simulation import ConfigError, SimulationConfig, with_settings
from cdpr_drake.statics import tension_distribution

SEED = CableRobot.preset("seed")
L_REF = inverse_kinematics(SEED, SEED.home_pose)


def _platform(pose_xyz, v=None):
    x = np.zeros(13)
    x[0] = 1.0  # identity quaternion
    x[4:7] = pose_xyz
    x[7:] = 0.0 if v is None else v
    return x


def test_cable_force_is_the_stretched_spring():
    model = WinchModel.from_robot(SEED, L_REF, coulomb=False)
    theta = np.full(8, 0.01)  # each spool reels in 0.1 mm
    tensions, force, slack = evaluate(model, _platform(SEED.home_pose[:3]), np.r_[theta, np.zeros(8)])
    l0 = L_REF - SEED.spool_radius * theta
    assert_allclose(tensions, SEED.cable_EA * (L_REF - l0) / l0, rtol=1e-12)
    _, n = inverse_kinematics(SEED, SEED.home_pose, return_units=True)
    assert_allclose(force[3:6], -(tensions[:, None] * n).sum(axis=0), atol=1e-12)
    # At rest, the stretched length under T is the geometric one: the exact law, both ways.
    assert_allclose(stretched_length(l0, tensions, SEED.cable_EA), L_REF, rtol=1e-12)
    assert_allclose(unstretched_length(L_REF, tensions, SEED.cable_EA), l0, rtol=1e-12)
    assert slack == 0


def test_slack_cable_gives_exactly_zero_force():
    model = WinchModel.from_robot(SEED, L_REF, coulomb=False)
    theta = np.zeros(8)
    theta[2] = -0.05  # spool 2 pays out 0.5 mm: cable 2 is slack
    spool = np.r_[theta, np.zeros(8)]
    tensions, _, slack = evaluate(model, _platform(SEED.home_pose[:3], v=np.r_[0, 0, 0, 0.01, 0, 0]), spool)
    assert tensions[2] == 0.0 and slack >= 1
    acc = np.empty(8)
    spool_acceleration(model, spool, np.zeros(8), tensions, acc)
    assert acc[2] == 0.0  # no torque, no tension, at rest: the slack spool stays put


def test_station_has_the_papers_named_parts_and_exported_ports():
    station = build_diagram(SEED, default_trajectory(SEED, duration=0.5))
    assert station.diagram.get_name() == "cdpr_simulation"
    for name in SUBSYSTEMS:
        assert station.diagram.GetSubsystemByName(name).get_name() == name
    assert station.station.get_name() == "cdpr_station"
    for name in STATION_SUBSYSTEMS:
        assert station.station.GetSubsystemByName(name).get_name() == name
    assert station.controller.GetSubsystemByName("ik").get_name() == "ik"
    for instance in ("ground", "platform"):
        assert station.plant.HasModelInstanceNamed(instance), instance
    exported = {station.diagram.get_output_port(i).get_name() for i in range(station.diagram.num_output_ports())}
    assert exported == set(STATION_OUTPUTS) | {"fault_detections"}  # the table lists every port, and no other
    lcm = pytest.importorskip("pydrake.lcm")
    hardware = build_diagram(
        SEED, default_trajectory(SEED, duration=0.5), None, LoopOptions(hardware=True, lcm=lcm.DrakeLcm("memq://"))
    )
    exported = {hardware.diagram.get_output_port(i).get_name() for i in range(hardware.diagram.num_output_ports())}
    assert exported == set(INTERFACE_OUTPUTS) | {"fault_detections"} and exported <= set(OUTPUT_PORTS)
    context = station.diagram.CreateDefaultContext()
    pose = station.output_port("platform_pose").Eval(context)
    assert_allclose(pose, station.pose0, atol=1e-12)  # the default state is the plan's start
    assert_allclose(station.output_port("estimated_pose").Eval(context), station.pose0, atol=1e-12)
    assert np.all(np.isinf(station.output_port("fault_detections").Eval(context)))
    assert "cable_controller" in station.diagram.GetGraphvizString(max_depth=1)


def test_static_hang_matches_the_tension_distribution():
    pose = np.array([0.03, -0.02, 0.14, 0, 0, 0])
    hold = task_space_path(SEED, [Waypoint(pose, 0.0), Waypoint(pose, 1.0)])
    log = run(build_diagram(SEED, hold, SimulationConfig.ideal()), t_final=1.5)
    late = log.t_tension > 1.2
    expected = tension_distribution(SEED, pose, method="qp").tensions
    # Exact model: the cables settle on the planned (minimum-norm) tensions within 0.1 N.
    assert_allclose(log.tensions[late].mean(axis=0), expected, atol=0.1)
    assert np.abs(log.actual_pose[log.t > 1.2] - pose).max() < 2e-5
    assert log.metrics["slack_events"] == 0


def test_free_platform_conserves_momentum_while_cables_are_slack():
    config = SimulationConfig(feedforward=False, pid={"kp": 0.0, "ki": 0.0, "kd": 0.0})
    station = build_diagram(SEED, default_trajectory(SEED, duration=0.5), config)
    station.plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    simulator = make_simulator(station)
    context = simulator.get_mutable_context()
    plant, winches = station.plant, station.winches
    winches_context = winches.GetMyMutableContextFromRoot(context)
    z = winches_context.get_discrete_state(winches.state_group).get_value().copy()
    winches.part("spool_state", z)[:] = np.r_[np.full(8, -20.0), np.zeros(8)]
    winches_context.SetDiscreteState(winches.state_group, z)
    plant_context = plant.GetMyMutableContextFromRoot(context)  # pay out 200 mm: every cable slack
    v0 = np.r_[0.3, -0.2, 0.5, 0.01, 0.02, -0.015]  # [w; v]
    plant.SetVelocities(plant_context, v0)
    h0 = plant.CalcSpatialMomentumInWorldAboutPoint(plant_context, [0, 0, 0])
    tensions = station.output_port("cable_tensions")
    for t in np.linspace(0.01, 0.3, 30):
        simulator.AdvanceTo(t)
        assert np.all(tensions.Eval(context) == 0.0)
    h1 = plant.CalcSpatialMomentumInWorldAboutPoint(plant_context, [0, 0, 0])
    assert_allclose(h1.translational(), h0.translational(), atol=1e-12)
    # Semi-explicit Euler conserves angular momentum of a free body to round-off per step.
    assert_allclose(h1.rotational(), h0.rotational(), atol=1e-9)


def test_short_move_tracks_within_the_targets():
    log = run(build_diagram(SEED, default_trajectory(SEED, duration=1.5, hold=0.25)))
    m = log.metrics
    assert m["rms_position_error_m"] < 0.5e-3 and m["max_position_error_m"] < 2e-3
    assert m["slack_events"] == 0
    assert m["min_tension_n"] > 0
    for key in (
        "rms_orientation_error_rad",
        "max_orientation_error_rad",
        "max_tension_n",
        "sim_seconds",
        "wall_seconds",
        "realtime_factor",
        "integrator",
        "time_step_s",
    ):
        assert key in m
    # The FK estimator follows the simulated platform (0.15 mm RMS: its input lags a 1 ms encoder sample),
    # on its branch: no warm solve needed the global fallback.
    assert m["rms_estimator_error_m"] < 0.3e-3
    assert m["estimator_cold_restarts"] == 0


def test_the_papers_cable_space_cubic_goes_slack_and_the_task_space_line_does_not():
    p0, p1 = np.array([-0.10, -0.06, 0.12, 0, 0, 0]), np.array([0.10, 0.06, 0.18, 0, 0, 0])
    paper = run(build_diagram(SEED, cable_space_cubic(SEED, p0, p1, 0.0, 2.0), space="cable"))
    line = run(build_diagram(SEED, task_space_path(SEED, [Waypoint(p0, 0.0), Waypoint(p1, 2.0)])))
    assert paper.metrics["slack_events"] > 0
    assert line.metrics["slack_events"] == 0
    assert paper.metrics["max_orientation_error_rad"] > 10 * line.metrics["max_orientation_error_rad"]


def test_default_gains_have_a_gain_margin_and_the_naive_ones_are_unstable():
    stable = loop_stability(SEED)
    assert stable.spectral_radius < 1 and stable.gain_margin > 2
    naive = loop_stability(SEED, SimulationConfig(control_period=1e-3, pid={"kp": 1.5, "ki": 30.0, "kd": 0.004}))
    assert naive.spectral_radius > 1


def test_recording_html_holds_the_animation():
    from pydrake.geometry import Meshcat, MeshcatParams

    params = MeshcatParams()
    params.host = "localhost"
    meshcat = Meshcat(params)
    station = build_diagram(
        SEED, default_trajectory(SEED, duration=0.3, hold=0.1), None, LoopOptions(meshcat=meshcat, record=True)
    )
    run(station, t_final=0.4)
    import base64
    import re

    html = meshcat.StaticHtml()
    # The scene and its animation are embedded as base64 msgpack blobs: decode and look inside.
    blobs = [base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html)]
    animation = [b for b in blobs if b"animation" in b]
    assert animation, "no animation in the recording"
    assert any(b"/cables/top_pp" in b for b in animation)
    assert any(b"platform" in b for b in animation)


def test_bad_config_is_rejected():
    with pytest.raises(ConfigError, match="integrator"):
        SimulationConfig(integrator="leapfrog")
    with pytest.raises(ConfigError, match="kp"):
        SimulationConfig(pid={"kp": -1.0})


def test_cli_simulate_writes_metrics_plots_and_recording(tmp_path):
    import json

    from cdpr_drake.cli import main

    waypoints = tmp_path / "move.yaml"
    waypoints.write_text(
        "space: task\nwaypoints:\n  - {xyz: [0.0, 0.0, 0.15]}\n  - {xyz: [0.05, 0.02, 0.16], duration: 0.6}\n"
    )
    out = tmp_path / "out"
    assert main(["simulate", "--waypoints", str(waypoints), "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["slack_events"] == 0 and metrics["rms_position_error_m"] < 0.5e-3
    for name in (
        "recording.html",
        "fig10_cable_lengths.png",
        "fig11_xyz_predicted_actual.png",
        "tensions.png",
        "tracking_error.png",
        "diagram.dot",
    ):
        assert (out / name).stat().st_size > 1000, name
    assert "cable_controller" in (out / "diagram.dot").read_text()


def test_interrupted_run_keeps_the_logs_up_to_the_interruption():
    traj = default_trajectory(SEED, duration=1.0, hold=0.25)

    def ctrl_c_halfway(fraction):
        if fraction >= 0.5:
            raise KeyboardInterrupt

    log = run(build_diagram(SEED, traj), progress=ctrl_c_halfway)
    assert log.interrupted and log.metrics["interrupted"]
    end = traj.end_time() + 0.5
    assert 0.45 * end < log.t[-1] < 0.55 * end  # everything simulated before Ctrl-C is there
    assert log.tensions.shape[0] == log.t.size and np.isfinite(log.metrics["rms_position_error_m"])


def test_limit_violations_name_slack_and_over_tension_but_not_a_taut_dip_below_f_min():
    from cdpr_drake.diagrams.simulation import limit_violations

    assert limit_violations(0, 59.0, SEED) == []
    assert limit_violations(3, 61.5, SEED) == [
        "3 slack events (a cable went slack)",
        "tension up to 61.50 N, above f_max 60 N",
    ]


def test_random_simulation_repeats_bit_for_bit_for_a_seed_and_differs_across_seeds():
    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import RandomSimulation

    config = SimulationConfig(encoders={"noise": 2e-3})
    station = build_diagram(SEED, default_trajectory(SEED, duration=0.2, hold=0.05), config)
    port = station.output_port("platform_pose")

    def output(system, context):
        return float(np.sum(port.Eval(context) * np.arange(1.0, 7.0)))

    def once(seed: int) -> float:
        return RandomSimulation(lambda g: make_simulator(station, g), output, 0.25, RandomGenerator(seed))

    a, b, c = once(7), once(7), once(8)
    assert a == b  # bit-identical
    assert a != c
    # Without noise the seed changes nothing: every other state starts at its default.
    quiet = build_diagram(SEED, default_trajectory(SEED, duration=0.2, hold=0.05))
    q_port = quiet.output_port("platform_pose")
    runs = [
        RandomSimulation(
            lambda g: make_simulator(quiet, g), lambda s, ctx: float(q_port.Eval(ctx)[2]), 0.25, RandomGenerator(s)
        )
        for s in (1, 2)
    ]
    assert runs[0] == runs[1]
    # and the run started at the plan's start (SetRandomContext resets to the defaults): it is on the plan.
    assert abs(runs[0] - quiet.trajectory.value(0.25)[2, 0]) < 2e-4


def test_only_the_symplectic_fixed_step_integrator_is_offered():
    # The winches hold the cables' force over a cable step: a Runge-Kutta scheme's stages would see a
    # held force, which is unstable at the seed's omega h of 1.3 (it diverged: 209 mm RMS, 1715 slack events).
    with pytest.raises(ConfigError, match="integrator"):
        SimulationConfig(integrator="runge_kutta3")
    with pytest.raises(ConfigError, match="whole multiple"):
        SimulationConfig(control_period=1e-3, time_step=3e-4)
    assert SimulationConfig(time_step=2.5e-4).time_step == 2.5e-4


def test_an_uncertain_cable_stiffness_is_drawn_once_per_run_by_the_seed():
    from pydrake.common import RandomGenerator

    config = SimulationConfig(plant={"ea_uncertainty": 0.2})
    # 0.4 s for the 0.25 m move: at 0.2 s (3.7 g) the designed loop lets a cable dip to 0 even without the draw
    station = build_diagram(SEED, default_trajectory(SEED, duration=0.4, hold=0.05), config)

    def drawn(seed: int) -> np.ndarray:
        simulator = make_simulator(station, RandomGenerator(seed))
        simulator.AdvanceTo(0.05)
        first = station.winches.model_in(simulator.get_context()).EA.copy()
        simulator.AdvanceTo(0.2)  # the same robot throughout the run
        assert_allclose(station.winches.model_in(simulator.get_context()).EA, first, rtol=0, atol=0)
        return first

    a, b, c = drawn(3), drawn(3), drawn(4)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    nominal = SEED.cable_EA * (1 + config.plant.ea_error)
    assert np.all(a != nominal) and np.all(np.abs(a / nominal - 1) < 1.0)  # a 20% spread about the plant's EA
    log = run(station)  # the run's own draw (the default seed's); the log's tensions are the drawn cables'
    exact = run(build_diagram(SEED, default_trajectory(SEED, duration=0.4, hold=0.05)))
    assert log.metrics["slack_events"] == 0
    # Other cables, other tension sharing: at the final hold some cable's tension differs by over 1%.
    assert np.max(np.abs(log.tensions[-1] / exact.tensions[-1] - 1)) > 0.01


@pytest.mark.parametrize("space", ["task", "cable"])
def test_the_precomputed_ik_tracks_as_the_online_ik(space):
    """ik: precomputed samples the plan's IK and feed-forward at the control ticks before the run: the same
    commands at the ticks, so the same run as the IK LeafSystem's (to rounding), in both spaces."""
    if space == "task":
        trajectory = default_trajectory(SEED, duration=0.4, hold=0.1)
    else:
        p0, p1 = SEED.home_pose, SEED.home_pose + np.r_[0.02, -0.01, 0.01, 0, 0, 0]
        trajectory = cable_space_cubic(SEED, p0, p1, 0.0, 0.4)
    online = run(build_diagram(SEED, trajectory, space=space), t_final=0.6)
    station = build_diagram(SEED, trajectory, SimulationConfig(control_period=1e-3, ik="precomputed"), space=space)
    assert "desired_spool_state" in [
        station.diagram.GetSubsystemByName("reference").get_output_port(i).get_name()
        for i in range(station.diagram.GetSubsystemByName("reference").num_output_ports())
    ]
    precomputed = run(station, t_final=0.6)
    assert np.abs(online.actual_pose[:, :3]).max() > 0.1  # a real move, not the origin
    assert_allclose(precomputed.actual_pose, online.actual_pose, atol=1e-9)
    assert_allclose(precomputed.torques, online.torques, atol=1e-6)


def test_the_precomputed_ik_is_for_the_projects_pid():
    with pytest.raises(ConfigError, match="ik"):
        SimulationConfig(ik="offline")
    with pytest.raises(ConfigError, match="precomputed"):
        build_diagram(
            SEED,
            default_trajectory(SEED, duration=0.2),
            SimulationConfig(ik="precomputed", controller="computed_torque"),
        )


def test_a_loop_built_to_a_final_time_runs_as_the_whole_plans_loop_to_that_time():
    """build_diagram(t_final=...) samples and plans only the plan's window (plan_window): the same run, to
    the last bit, and no run past it."""
    trajectory = default_trajectory(SEED, duration=2.0, hold=0.25)
    whole = run(build_diagram(SEED, trajectory), t_final=0.8)
    station = build_diagram(SEED, trajectory, t_final=0.8)
    assert station.trajectory.end_time() < trajectory.end_time()  # a window, not the whole plan
    assert station.feedforward.tensions.end_time() < trajectory.end_time()
    windowed = run(station)
    assert windowed.t[-1] == pytest.approx(0.8) and np.array_equal(windowed.t, whole.t)
    assert np.array_equal(windowed.actual_pose, whole.actual_pose)
    assert np.array_equal(windowed.torques, whole.torques)
    with pytest.raises(ConfigError, match="past the 0.8 s"):
        run(station, t_final=1.0)
    with pytest.raises(ConfigError, match="t_final"):
        build_diagram(SEED, trajectory, t_final=-1.0)


def test_a_plan_window_keeps_whole_segments_through_the_pad():
    from cdpr_drake.planning.trajectories import TrajectoryError, plan_window

    trajectory = default_trajectory(SEED, duration=2.0, hold=0.25)
    assert plan_window(trajectory, None) is trajectory and plan_window(trajectory, 5.0) is trajectory
    window = plan_window(trajectory, 0.5, pad=0.2)
    assert 0.7 <= window.end_time() < trajectory.end_time()
    k = trajectory.get_segment_index(0.7)
    assert window.get_number_of_segments() == k + 1
    t = np.linspace(0.0, window.end_time(), 50)
    # Bit for bit inside the window; at its very end the whole plan evaluates the next segment's start (a
    # straight line is an exact quintic there, whose end is rounded in the last bit).
    assert_allclose(window.vector_values(t[:-1]), trajectory.vector_values(t[:-1]), atol=0, rtol=0)
    assert_allclose(window.vector_values(t[-1:]), trajectory.vector_values(t[-1:]), atol=1e-15, rtol=0)
    with pytest.raises(TrajectoryError, match="before the plan starts"):
        plan_window(trajectory, -3.0)


@pytest.mark.parametrize("t_final", [0.0, -1.0, float("nan"), float("inf"), 1e308, 2e6])
def test_a_run_to_no_reachable_time_is_refused(t_final):
    station = build_diagram(SEED, default_trajectory(SEED, duration=0.2))
    with pytest.raises(ConfigError, match="t_final"):
        run(station, t_final=t_final)


def test_a_windowed_loop_is_designed_at_the_whole_plans_poses():
    """On seed_crossed the auto gains depend on the poses they are designed at: a loop built for the first
    0.5 s of a 3 s move has the whole move's gains and runs as its loop does (a review found kp 0.0036
    against 0.585 when the window's poses were used)."""
    robot = CableRobot.preset("seed_crossed")
    trajectory = default_trajectory(robot, duration=3.0, hold=0.5)
    windowed = build_diagram(robot, trajectory, t_final=0.5)
    whole = build_diagram(robot, trajectory)
    assert windowed.config.pid.kp == whole.config.pid.kp and windowed.config.pid.kd == whole.config.pid.kd
    a, b = run(windowed), run(whole, t_final=0.5)
    assert np.array_equal(a.actual_pose, b.actual_pose) and np.array_equal(a.torques, b.torques)


def test_the_precomputed_ik_is_refused_with_faults():
    from cdpr_drake.settings.fault_schedule import Fault, FaultSchedule

    faults = FaultSchedule((Fault("cable_break", 1, 0.5),))
    with pytest.raises(ConfigError, match="supervisor"):
        build_diagram(
            SEED, default_trajectory(SEED, duration=0.5), SimulationConfig(ik="precomputed"), LoopOptions(faults=faults)
        )


# ------------------------------------- events between cable steps (issue 43, item 4)
@pytest.mark.parametrize(
    ("name", "value"), [("logging.log_period", 1e-4), ("logging.log_period", 2.5e-3), ("estimator_period", 1.5e-3)]
)
def test_an_event_period_between_cable_steps_is_refused_before_the_run(name, value):
    """A log every 0.1 ms against the 1 ms step split every plant step: 0.18 m of error, NaN with drawing."""
    with pytest.raises(ConfigError, match=f"field '{name}': .* is not a whole multiple of the cable step 0.001 s"):
        config = with_settings(SimulationConfig(control_period=1e-3), {name: value})
        build_diagram(SEED, default_trajectory(SEED, duration=0.5, hold=0.1), config)


def test_the_drawing_period_is_a_whole_number_of_cable_steps():
    config = SimulationConfig(time_step=1e-3, logging={"visual_fps": 30.0})
    assert config.drawing_period() == pytest.approx(0.033, abs=1e-15)
    assert (
        SimulationConfig(time_step=1e-2, control_period=1e-2, logging={"visual_fps": 1000.0}).drawing_period() == 1e-2
    )
    assert SimulationConfig(
        time_step=2.5e-4, control_period=1e-3, logging={"visual_fps": 10.0}
    ).drawing_period() == pytest.approx(0.1)
