"""The open station: its ports, a user's controller outside it, the LCM hardware interface."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

import cdpr_drake
from cdpr_drake import CableRobot
from cdpr_drake.cables.winch_law import nominal_unstretched_length
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.diagrams import (
    STATION_INPUTS,
    STATION_OUTPUTS,
    build_diagram,
    make_reference,
    make_simulator,
    make_station,
    run,
)
from cdpr_drake.diagrams.hardware import INTERFACE_OUTPUTS, make_station_interface
from cdpr_drake.diagrams.lcm_loop import run_over_lcm
from cdpr_drake.diagrams.loop import simulator_for
from cdpr_drake.diagrams.simulation import poses_from_states
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.planning.feedforward import static_tensions
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.settings.scenario import load_scenario
from cdpr_drake.settings.simulation import SimulationConfig

SEED = CableRobot.preset("seed")


class SpoolPd(LeafSystem):
    """A user's controller: a PD on the spool angles about the IK of the desired pose, plus the planned tensions."""

    def __init__(self, robot: CableRobot, kp: np.ndarray, kd: np.ndarray) -> None:
        super().__init__()
        n = robot.n_cables
        self.robot, self.kp, self.kd = robot, kp, kd
        self.L_ref = inverse_kinematics(robot, robot.home_pose)
        self.pose = self.DeclareVectorInputPort("desired_pose", 12)
        self.tensions = self.DeclareVectorInputPort("feedforward_tensions", n)
        self.spools = self.DeclareVectorInputPort("measured_spool_state", 2 * n)
        self.DeclareVectorOutputPort("spool_torque", n, self.calc)

    def calc(self, context, output: BasicVector) -> None:
        r, n = self.robot, self.robot.n_cables
        f = self.tensions.Eval(context)
        theta_d = (
            self.L_ref - nominal_unstretched_length(inverse_kinematics(r, self.pose.Eval(context)[:6]), f, r.cable_EA)
        ) / r.spool_radius
        x = self.spools.Eval(context)
        output.SetFromVector(r.spool_radius * f + self.kp * (theta_d - x[:n]) - self.kd * x[n:])


@pytest.fixture(scope="module")
def move():
    return default_trajectory(SEED, duration=1.0)


def test_the_station_alone_lists_its_ports_and_holds_on_fixed_torques():
    station = make_station(SEED)
    assert station.get_name() == "cdpr_station"
    inputs = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert inputs == set(STATION_INPUTS)
    assert set(STATION_OUTPUTS) <= outputs
    config = build_diagram(SEED, default_trajectory(SEED, duration=0.5)).config
    station = make_station(SEED, config)
    simulator = simulator_for(station, config)
    context = simulator.get_mutable_context()
    f = static_tensions(SEED, SEED.home_pose[None], float(config.tension_margin))[0]
    station.GetInputPort("spool_torque").FixValue(context, SEED.spool_radius * f)
    simulator.AdvanceTo(0.5)
    pose = station.GetOutputPort("platform_pose").Eval(context)
    assert np.linalg.norm(pose[:3] - SEED.home_pose[:3]) < 2e-3  # held near home by the holding torques
    assert station.GetOutputPort("cable_tensions").Eval(context).min() > 0.5 * f.min()


def test_a_users_controller_wired_by_hand_and_by_build_diagram_gives_the_same_log(move):
    default = build_diagram(SEED, move)
    kp, kd = (np.asarray(default.config.per_cable(k)) for k in ("pid.kp", "pid.kd"))  # the designed PID's, no integral
    # by hand: reference -> the user's PD -> station
    builder = DiagramBuilder()
    reference = builder.AddSystem(make_reference(move, "task", default.feedforward))
    station = builder.AddSystem(make_station(SEED, default.config, pose0=default.pose0, theta0=default.theta0))
    pd = builder.AddSystem(SpoolPd(SEED, kp, kd))
    for name in ("desired_pose", "feedforward_tensions"):
        builder.Connect(reference.GetOutputPort(name), pd.GetInputPort(name))
    builder.Connect(station.GetOutputPort("measured_spool_state"), pd.GetInputPort("measured_spool_state"))
    builder.Connect(pd.get_output_port(), station.GetInputPort("spool_torque"))
    builder.Connect(reference.GetOutputPort("feedforward_tensions"), station.GetInputPort("feedforward_tensions"))
    logger = LogVectorOutput(station.GetOutputPort("plant_state"), builder, default.config.logging.log_period)
    simulator = simulator_for(builder.Build(), default.config)
    for k in range(1, 51):  # the stops run() makes (its 50 progress chunks)
        simulator.AdvanceTo(1.5 * k / 50)
    by_hand = logger.FindLog(simulator.get_context()).data().T
    # the same controller through build_diagram
    custom = build_diagram(SEED, move, controller=SpoolPd(SEED, kp, kd))
    assert custom.controller_kind == "custom"
    log = run(custom, t_final=1.5)
    assert log.actual_pose.shape == (by_hand.shape[0], 6)
    assert_allclose(log.actual_pose, poses_from_states(by_hand), rtol=0, atol=1e-9)
    assert log.metrics["loop"] == {
        "checked": False,
        "reason": "a user's System: the loop check knows the registered controllers (ControllerVariant)",
    }
    assert log.metrics["max_position_error_m"] < 5e-3  # a PD that holds the move, if loosely
    assert log.metrics["slack_events"] == 0


def test_a_controller_with_a_wrong_port_is_refused_by_name(move):
    class Bad(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareVectorInputPort("desired_spool_angle", 8)
            self.DeclareVectorOutputPort("spool_torque", 8, lambda c, o: None)

    with pytest.raises(ConfigError, match="input 'desired_spool_angle' names no output"):
        build_diagram(SEED, move, controller=Bad())


@pytest.mark.slow
def test_the_loop_over_lcm_against_the_driver_simulator_tracks_as_the_direct_loop(move):
    direct = run(build_diagram(SEED, move))
    over_lcm = run_over_lcm(SEED, move)  # memq://: in-process only
    assert over_lcm.t[-1] == pytest.approx(direct.t[-1])
    assert over_lcm.max_position_error_m <= 2.0 * direct.metrics["max_position_error_m"]
    assert over_lcm.rms_position_error_m <= 2.0 * direct.metrics["rms_position_error_m"]
    assert over_lcm.tensions.min() > 0.0  # no slack


def test_the_hardware_interface_has_the_command_port_and_the_measured_outputs():
    from pydrake.lcm import DrakeLcm

    interface = make_station_interface(SEED, None, lcm=DrakeLcm("memq://"))
    assert interface.HasInputPort("spool_torque")
    exported = {interface.get_output_port(i).get_name() for i in range(interface.num_output_ports())}
    assert exported == set(INTERFACE_OUTPUTS)  # the table lists every port, and no other
    assert not interface.HasOutputPort("plant_state")  # a real robot does not report its true state
    context = interface.CreateDefaultContext()  # before any status: at rest at home
    assert_allclose(interface.GetOutputPort("estimated_pose").Eval(context), SEED.home_pose)


@pytest.mark.subprocess
def test_the_checked_in_lcm_types_are_what_lcm_gen_makes(tmp_path):
    gen = shutil.which("lcm-gen") or (Path(sys.executable).parent / "lcm-gen")
    if not Path(gen).exists():
        pytest.skip("lcm-gen is not installed (pip install lcm, part of the test extra)")
    source = Path(cdpr_drake.__file__).parent / "lcmtypes"
    definitions = sorted(source.glob("*.lcm"))
    assert [p.stem for p in definitions] == ["cdpr_command_t", "cdpr_status_t"]
    subprocess.run([str(gen), "--python", "--ppath", str(tmp_path), *map(str, definitions)], check=True)
    for made in sorted((tmp_path / "lcmtypes").glob("*.py")):
        assert made.read_text() == (source / made.name).read_text(), made.name


def test_the_station_unconnected_holds_its_default_state():
    config = build_diagram(SEED, default_trajectory(SEED, duration=0.5)).config
    station = make_station(SEED, config)
    simulator = simulator_for(station, config)  # no input fixed: the drivers hold the static tensions
    simulator.AdvanceTo(0.5)
    pose = station.GetOutputPort("platform_pose").Eval(simulator.get_context())
    assert np.linalg.norm(pose[:3] - SEED.home_pose[:3]) < 2e-3
    assert station.GetOutputPort("cable_tensions").Eval(simulator.get_context()).min() > 0.0


EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_a_scenario_file_loads_typed_and_refuses_what_is_wrong(tmp_path):
    scenario = load_scenario(str(EXAMPLES / "scenario_paper.yaml"))
    assert scenario.robot == "seed"
    assert scenario.waypoints == str(EXAMPLES / "waypoints_paper.yaml")  # relative to the scenario's folder
    assert scenario.config().encoders.noise == 1.0e-4
    assert [f.spec() for f in scenario.faults] == ["encoder_noise:top_pp:3.0:0.003"]
    assert scenario.hardware.enabled is False
    for text, match in (
        ("robt: seed\n", "robt"),
        ("settings: {kp_gain: 3}\n", "kp_gain"),
        ("hardware: {enabled: maybe}\n", "enabled"),
        ("t_final: soon\n", "soon"),
        ("settings: {time_step: -1.0}\n", "time_step"),
        ("mode: sideways\n", "mode"),
    ):
        path = tmp_path / "bad.yaml"
        path.write_text(text)
        with pytest.raises(ConfigError, match=match):
            load_scenario(str(path))


def test_simulate_scenario_runs_the_lcm_loop_from_the_command_line(tmp_path, capsys):
    from cdpr_drake.cli import main

    path = tmp_path / "lcm.yaml"
    path.write_text("robot: seed\nt_final: 1.0\nhardware: {enabled: true}\n")
    assert main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")]) == 0
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["slack_events"] == 0
    assert metrics["max_position_error_m"] <= 2.0 * metrics["direct_max_position_error_m"]
    assert "over LCM (memq://)" in capsys.readouterr().out
    assert main(["simulate", "--scenario", str(path), "--waypoints", "x.yaml", "--out", str(tmp_path / "o2")]) == 2


def test_the_ik_is_evaluated_once_per_control_step(monkeypatch):
    from cdpr_drake.systems import ik

    calls = []
    original = ik.InverseKinematicsSystem._calc_spool

    def counted(self, context, output):
        calls.append(context.get_time())
        original(self, context, output)

    monkeypatch.setattr(ik.InverseKinematicsSystem, "_calc_spool", counted)
    config = SimulationConfig(control_period=1e-3, time_step=5e-4)  # two cable steps per control period
    station = build_diagram(SEED, default_trajectory(SEED, duration=0.5), config)
    calls.clear()
    simulator = make_simulator(station)
    simulator.AdvanceTo(0.2)
    ticks = np.unique(np.round(np.array(calls) / station.config.control_period, 9))
    assert len(calls) == len(ticks)  # no tick evaluated twice, no cable step between ticks
    assert np.allclose(ticks, np.round(ticks))  # only at control ticks
    assert len(calls) in (200, 201)


USER_MODULE = '''
import numpy as np
from pydrake.systems.framework import LeafSystem


class Hold(LeafSystem):
    """A user's PD: holds the spools at their start angles, plus the planned tensions."""

    def __init__(self, robot, theta0, kp, kd):
        super().__init__()
        n = robot.n_cables
        self.rho, self.theta0, self.kp, self.kd = robot.spool_radius, theta0, kp, kd
        self.tensions = self.DeclareVectorInputPort("feedforward_tensions", n)
        self.spools = self.DeclareVectorInputPort("measured_spool_state", 2 * n)
        self.DeclareVectorOutputPort("spool_torque", n, self.calc)

    def calc(self, context, output):
        x, n = self.spools.Eval(context), len(self.theta0)
        output.SetFromVector(self.rho * self.tensions.Eval(context) + self.kp * (self.theta0 - x[:n]) - self.kd * x[n:])


def make(robot, config):
    from cdpr_drake.diagrams.station import rest_state
    from cdpr_drake.kinematics import inverse_kinematics

    theta0 = rest_state(robot, robot.home_pose, config.tension_margin, inverse_kinematics(robot, robot.home_pose))
    return Hold(robot, theta0, np.asarray(config.per_cable("pid.kp")), np.asarray(config.per_cable("pid.kd")))


def broken(robot, config):
    return 42
'''


def test_a_users_controller_factory_runs_from_a_scenario_and_bad_ones_are_refused(tmp_path, monkeypatch, capsys):
    from cdpr_drake.cli import main

    (tmp_path / "my_hold.py").write_text(USER_MODULE)
    (tmp_path / "my_bad.py").write_text("raise RuntimeError('my bug')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    xyz = ", ".join(f"{v:g}" for v in SEED.home_pose[:3])
    (tmp_path / "hold.yaml").write_text(
        "robot: seed\nwaypoints: hold_waypoints.yaml\ncontroller: my_hold:make\nt_final: 0.5\n"
    )
    (tmp_path / "hold_waypoints.yaml").write_text(
        "space: task\nwaypoints:\n"
        f"  - {{xyz: [{xyz}], rpy_deg: [0, 0, 0], time: 0.0}}\n"
        f"  - {{xyz: [{xyz}], rpy_deg: [0, 0, 0], time: 0.3}}\n"
    )
    assert main(["simulate", "--scenario", str(tmp_path / "hold.yaml"), "--out", str(tmp_path / "out")]) == 0
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["controller"] == "custom" and metrics["loop"]["checked"] is False
    assert metrics["max_position_error_m"] < 1e-3 and metrics["slack_events"] == 0
    for spec, message in (
        ("my_bad:make", "importing my_bad failed: RuntimeError: my bug"),
        ("my_hold:nothing", "my_hold has no function 'nothing'"),
        ("my_hold:broken", "returned int, not a Drake System"),
        ("no_such_module:make", "no module 'no_such_module'"),
        (".relative:make", "expected package.module:function"),
    ):
        (tmp_path / "bad.yaml").write_text(f"robot: seed\ncontroller: '{spec}'\nt_final: 0.2\n")
        capsys.readouterr()
        assert main(["simulate", "--scenario", str(tmp_path / "bad.yaml"), "--out", str(tmp_path / "o3")]) == 2
        assert message in capsys.readouterr().err


class _Commander(LeafSystem):
    """Commands ``torques`` with a new utime every tick until ``t_stop``, then repeats its last message (a
    controller that hangs: the drivers hear no new command)."""

    def __init__(self, torques: np.ndarray, t_stop: float) -> None:
        super().__init__()
        from pydrake.common.value import AbstractValue

        from cdpr_drake.lcmtypes import cdpr_command_t

        self._torques, self._t_stop, self._type = np.asarray(torques, float), t_stop, cdpr_command_t
        self.DeclareAbstractOutputPort("command", lambda: AbstractValue.Make(cdpr_command_t()), self._calc)

    def _calc(self, context, output) -> None:
        msg = self._type()
        msg.utime = int(round(min(context.get_time(), self._t_stop) * 1e6))
        msg.num_cables = len(self._torques)
        msg.spool_torque = [float(v) for v in self._torques]
        output.set_value(msg)


def _hung_controller_run(timeout_periods: int, t_end: float = 0.6):
    """The driver simulator under a controller that pulls one cable harder and hangs at 0.1 s."""
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem

    from cdpr_drake.diagrams.hardware import make_driver_simulator
    from cdpr_drake.diagrams.station import station_settings
    from cdpr_drake.lcmtypes import cdpr_command_t

    config = station_settings(
        SEED, SimulationConfig(control_period=1e-3, command_timeout_periods=timeout_periods), SEED.home_pose
    )
    lcm = DrakeLcm("memq://")
    f0 = static_tensions(SEED, SEED.home_pose[None], float(config.tension_margin))[0]
    torques = SEED.spool_radius * f0 * np.r_[1.3, np.ones(SEED.n_cables - 1)]
    builder = DiagramBuilder()
    bus = builder.AddSystem(LcmInterfaceSystem(lcm))
    driver = builder.AddSystem(make_driver_simulator(SEED, config, lcm))
    interface = builder.AddSystem(make_station_interface(SEED, config, lcm=lcm, estimator=False))
    commander = builder.AddSystem(_Commander(torques, 0.1))
    period = config.control_period
    publisher = builder.AddSystem(
        LcmPublisherSystem.Make(
            "CDPR_COMMAND", cdpr_command_t, bus, publish_period=period, publish_offset=0.95 * period
        )
    )
    builder.Connect(commander.get_output_port(), publisher.get_input_port())
    flag = LogVectorOutput(driver.GetOutputPort("command_timed_out"), builder, period)
    status_flag = LogVectorOutput(interface.GetOutputPort("command_timed_out"), builder, period)
    pose = LogVectorOutput(driver.GetOutputPort("platform_pose"), builder, period)
    builder.ExportInput(interface.GetInputPort("spool_torque"), "unused")
    diagram = builder.Build()
    simulator = simulator_for(diagram, config)
    diagram.GetInputPort("unused").FixValue(simulator.get_mutable_context(), np.zeros(SEED.n_cables))
    simulator.Initialize()
    simulator.AdvanceTo(t_end)
    context = simulator.get_context()
    return flag.FindLog(context), status_flag.FindLog(context), pose.FindLog(context)


def test_a_driver_that_hears_no_command_holds_the_static_tensions_and_says_so():
    """Issue 43: no heartbeat or timeout, a real driver kept the last torque; now after 20 control periods
    of silence it holds the static tensions at its measured pose, and the status says so."""
    flag, status_flag, pose = _hung_controller_run(20)
    t, timed_out = flag.sample_times(), flag.data()[0]
    assert not timed_out[t < 0.1 + 0.019].any()  # commands flowed, then 20 periods of grace
    assert timed_out[t > 0.1 + 0.022].all()
    assert status_flag.data()[0][-1] == 1.0  # the controller hears it in the status
    # Held: the platform settles where it was; under the last (pulling) torque it kept moving.
    p = pose.data()[:3].T
    held_drift = np.linalg.norm(p[-1] - p[np.searchsorted(pose.sample_times(), 0.3)])
    flag_never, _, pose_never = _hung_controller_run(10**6)
    assert not flag_never.data()[0].any()
    q = pose_never.data()[:3].T
    pulled_drift = np.linalg.norm(q[-1] - q[np.searchsorted(pose_never.sample_times(), 0.3)])
    assert held_drift < 0.1 * pulled_drift, (held_drift, pulled_drift)
