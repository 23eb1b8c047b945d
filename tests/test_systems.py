"""Each LeafSystem alone: a default context, fixed inputs, one evaluation or update, the numbers.

A failure here names the system that broke; the station's tests (test_simulation) check the wiring.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.math import RigidTransform, RollPitchYaw

from cdpr_drake import CableRobot, inverse_kinematics
from cdpr_drake.cables.sag import sag_tension_distribution
from cdpr_drake.cables.winch_law import WinchModel, elastic_catenary, nominal_unstretched_length
from cdpr_drake.settings.fault_schedule import KINDS, Fault, FaultSchedule
from cdpr_drake.statics import tension_distribution
from cdpr_drake.systems import (
    CableSpaceReference,
    CableVisualizer,
    CarriedBrickVisualizer,
    FaultMonitor,
    Gripper,
    HeldBrick,
    InverseKinematicsSystem,
    Supervisor,
    TeleopCommand,
    Winches,
)
from cdpr_drake.systems.platform_pose import PlatformPose

SEED = CableRobot.preset("seed")
N = SEED.n_cables
L_REF = inverse_kinematics(SEED, SEED.home_pose)
HOME = SEED.home_pose


def _x_P(pose=HOME, v=None):
    q = RollPitchYaw(pose[3:]).ToQuaternion()
    return np.r_[q.w(), q.x(), q.y(), q.z(), pose[:3], np.zeros(6) if v is None else v]


def _winches(faults=None, counts=4096, noise=0.0, theta0=None):
    model = WinchModel.from_robot(SEED, L_REF, coulomb=False)
    theta0 = np.full(N, 0.01) if theta0 is None else theta0
    winches = Winches(
        model, torque_limit=SEED.torque_max, time_step=1e-3, control_period=1e-3, encoder_counts=counts,
        filter_hz=400.0, theta0=theta0, x_P0=_x_P(), faults=faults, noise_rms=noise,
    )  # fmt: skip
    return winches, model


def _out(winches, context, name):
    """The part ``name`` of the winches' output (the station's port of that name)."""
    return winches.part(name, winches.GetOutputPort("winch_state").Eval(context))


def _meshcat() -> Meshcat:
    params = MeshcatParams()
    params.host = "localhost"
    return Meshcat(params)


def test_winches_default_state_is_the_spools_at_rest_with_their_tensions():
    winches, model = _winches()
    context = winches.CreateDefaultContext()
    spools = _out(winches, context, "spool_state")
    assert_allclose(spools, np.r_[np.full(N, 0.01), np.zeros(N)])
    l0 = L_REF - SEED.spool_radius * 0.01
    assert_allclose(_out(winches, context, "cable_tensions"), SEED.cable_EA * (L_REF - l0) / l0)
    q = 2 * np.pi / 4096
    measured = _out(winches, context, "measured_spool_state")[:N]
    assert_allclose(measured, np.round(0.01 / q) * q)  # quantised to a count


def test_winches_step_latches_the_clipped_torque_and_steps_the_spools():
    winches, model = _winches(counts=0)
    context = winches.CreateDefaultContext()
    winches.GetInputPort("plant_state").FixValue(context, _x_P())
    command = np.r_[np.full(N - 1, 0.05), 5.0]  # the last beyond the 0.4 N m limit
    winches.GetInputPort("spool_torque").FixValue(context, command)
    tensions = _out(winches, context, "cable_tensions").copy()
    update = winches.EvalUniquePeriodicDiscreteUpdate(context)
    torque = winches.part("spool_torques", update.get_value(winches.state_group))
    assert_allclose(torque, np.r_[np.full(N - 1, 0.05), SEED.torque_max[-1]])
    # Semi-implicit Euler: theta_dot = h (tau - rho T - b theta_dot) / J, theta += h theta_dot.
    acc = (torque - SEED.spool_radius * tensions) / SEED.rotor_inertia
    spools = winches.part("spool_state", update.get_value(winches.state_group))
    assert_allclose(spools[N:], 1e-3 * acc, rtol=1e-12)
    assert_allclose(spools[:N], 0.01 + 1e-3 * spools[N:], rtol=1e-12)
    assert_allclose(winches.part("cable_tensions", update.get_value(winches.state_group)), tensions, rtol=1e-12)


def test_winches_break_a_cable_and_slip_an_encoder_at_their_times():
    faults = FaultSchedule((Fault("cable_break", 2, 0.5), Fault("encoder_slip", 4, 0.5, 0.1)))
    winches, _ = _winches(faults=faults, counts=0)
    context = winches.CreateDefaultContext()
    winches.GetInputPort("plant_state").FixValue(context, _x_P())
    winches.GetInputPort("spool_torque").FixValue(context, np.zeros(N))
    before = winches.EvalUniquePeriodicDiscreteUpdate(context)
    assert winches.part("cable_tensions", before.get_value(winches.state_group))[2] > 0
    context.SetTime(0.5)
    after = winches.EvalUniquePeriodicDiscreteUpdate(context)
    assert winches.part("cable_tensions", after.get_value(winches.state_group))[2] == 0.0
    measured = winches.part("measured_spool_state", after.get_value(winches.state_group))[:N]
    assert measured[4] == pytest.approx(0.01 + 0.1) and measured[3] == pytest.approx(0.01)


def test_winches_noise_comes_from_the_input_port():
    winches, _ = _winches(counts=0, noise=1e-3)
    context = winches.CreateDefaultContext()
    winches.GetInputPort("plant_state").FixValue(context, _x_P())
    winches.GetInputPort("spool_torque").FixValue(context, np.zeros(N))
    winches.GetInputPort("encoder_noise").FixValue(context, np.arange(N, dtype=float))
    update = winches.EvalUniquePeriodicDiscreteUpdate(context)
    measured = winches.part("measured_spool_state", update.get_value(winches.state_group))[:N]
    assert_allclose(measured, 0.01 + 1e-3 * np.arange(N))


def test_ik_system_pays_out_the_nominal_unstretched_length():
    model = WinchModel.from_robot(SEED, L_REF)
    ik = InverseKinematicsSystem(model)
    context = ik.CreateDefaultContext()
    pose = np.array([0.03, -0.02, 0.16, 0.02, -0.01, 0.05])
    f = np.linspace(2.0, 6.0, N)
    ik.GetInputPort("desired_pose").FixValue(context, np.r_[pose, np.zeros(6)])
    ik.GetInputPort("feedforward_tensions").FixValue(context, f)
    spool = ik.GetOutputPort("spool_state").Eval(context)
    l = inverse_kinematics(SEED, pose)
    assert_allclose(spool[:N], (L_REF - nominal_unstretched_length(l, f, SEED.cable_EA)) / SEED.spool_radius)
    assert_allclose(spool[N:], 0.0)
    assert_allclose(ik.GetOutputPort("planned_pose").Eval(context), pose)


def test_cable_space_reference_passes_the_lengths_to_the_spools():
    model = WinchModel.from_robot(SEED, L_REF)
    system = CableSpaceReference(model)
    context = system.CreateDefaultContext()
    l, l_dot = L_REF + 0.001, np.full(N, 0.02)
    system.GetInputPort("desired_cable_lengths").FixValue(context, np.r_[l, l_dot])
    system.GetInputPort("feedforward_tensions").FixValue(context, np.zeros(N))
    spool = system.GetOutputPort("spool_state").Eval(context)
    assert_allclose(spool, np.r_[-0.001 / SEED.spool_radius, -l_dot / SEED.spool_radius])


def _monitor_step(monitor, context, torque, ff_torque, ff_tension, measured, desired):
    for name, value in (
        ("torque", torque),
        ("feedforward_torque", ff_torque),
        ("feedforward_tensions", ff_tension),
        ("measured_spool_state", measured),
        ("desired_spool_state", desired),
    ):
        monitor.GetInputPort(name).FixValue(context, value)
    update = monitor.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(update)


def test_fault_monitor_detects_a_lost_tension_after_ten_samples():
    theta0 = np.zeros(N)
    monitor = FaultMonitor(SEED, 1e-3, theta0)
    context = monitor.CreateDefaultContext()
    assert monitor.GetOutputPort("any_fault").Eval(context)[0] == 0.0
    rho = SEED.spool_radius
    ff = np.full(N, 5.0)
    torque = rho * ff
    torque[3] = 0.0  # the controller stops pulling on cable 3: it lost its tension
    still = np.zeros(2 * N)
    for k in range(200):
        context.SetTime(1e-3 * k)
        _monitor_step(monitor, context, torque, rho * ff, ff, still, still)
    times = monitor.GetOutputPort("detection_times").Eval(context).reshape(len(KINDS), N)
    row = KINDS.index("cable_break")
    assert np.isfinite(times[row, 3]) and np.isinf(np.delete(times[row], 3)).all()
    assert monitor.GetOutputPort("any_fault").Eval(context)[0] == 1.0


def test_supervisor_holds_the_plan_from_the_first_fault():
    supervisor = Supervisor(12, N, 1e-3)
    context = supervisor.CreateDefaultContext()
    plan = np.r_[HOME, np.full(6, 0.1)]
    supervisor.GetInputPort("plan").FixValue(context, plan)
    supervisor.GetInputPort("feedforward_tensions").FixValue(context, np.full(N, 3.0))
    supervisor.GetInputPort("feedforward_torque").FixValue(context, np.full(N, 0.03))
    supervisor.GetInputPort("detection_times").FixValue(context, np.full(4 * N, np.inf))
    supervisor.GetInputPort("fault").FixValue(context, [0.0])
    assert_allclose(supervisor.GetOutputPort("plan").Eval(context), plan)  # passes through
    supervisor.GetInputPort("fault").FixValue(context, [1.0])
    context.SetTime(0.25)
    context.SetDiscreteState(supervisor.EvalUniquePeriodicDiscreteUpdate(context))
    supervisor.GetInputPort("plan").FixValue(context, np.r_[HOME + 0.01, np.zeros(6)])
    assert_allclose(supervisor.GetOutputPort("plan").Eval(context), np.r_[HOME, np.zeros(6)])  # held, at rest
    assert supervisor.GetOutputPort("stopped_at").Eval(context)[0] == 0.25
    assert supervisor.GetOutputPort("action").Eval(context)[0] == 1.0


def test_teleop_command_moves_towards_a_feasible_target_and_reports_a_refused_one():
    command = TeleopCommand(SEED, 1e-3)
    context = command.CreateDefaultContext()
    assert_allclose(command.GetOutputPort("desired_pose").Eval(context), np.r_[HOME, np.zeros(6)])
    f0 = tension_distribution(SEED, HOME, method="qp").tensions
    assert_allclose(command.GetOutputPort("feedforward_tensions").Eval(context), f0)
    target = HOME + np.r_[0.02, 0.0, 0.0, 0.0, 0.0, 0.0]
    command.GetInputPort("target_pose").FixValue(context, RigidTransform(target[:3]))
    context.SetDiscreteState(command.EvalUniquePeriodicDiscreteUpdate(context))
    plan = command.GetOutputPort("desired_pose").Eval(context)
    w = 2 * np.pi * 1.5
    assert plan[6] == pytest.approx(1e-3 * w * w * 0.02)  # one filter step towards the target
    assert command.GetOutputPort("refusals").Eval(context)[0] == 0
    command.GetInputPort("target_pose").FixValue(context, RigidTransform([0.0, 0.0, 0.295]))
    context.SetTime(0.5)
    context.SetDiscreteState(command.EvalUniquePeriodicDiscreteUpdate(context))
    refusals = command.GetOutputPort("refusals").Eval(context)
    assert refusals[0] == 1 and refusals[1] == 0.5 and refusals[4] == pytest.approx(0.295)
    assert command.GetOutputPort("target_feasible").Eval(context)[0] == 0.0


def test_gripper_holds_and_releases_as_state():
    gripper = Gripper()
    context = gripper.CreateDefaultContext()
    assert gripper.GetOutputPort("held_brick").Eval(context).size is None
    X_PB = RigidTransform([0.0, 0.0, -0.05])
    gripper.hold(context, [0.2, 0.1, 0.05], X_PB)
    held = gripper.GetOutputPort("held_brick").Eval(context)
    assert_allclose(held.size, [0.2, 0.1, 0.05]) and held.X_PB.IsExactlyEqualTo(X_PB)
    reset = gripper.CreateDefaultContext()  # a fresh (or reset) context holds nothing
    assert gripper.GetOutputPort("held_brick").Eval(reset).size is None
    gripper.release(context)
    assert gripper.GetOutputPort("held_brick").Eval(context).size is None


def test_platform_pose_reads_the_quaternion_state():
    system = PlatformPose()
    context = system.CreateDefaultContext()
    pose = np.array([0.01, 0.02, 0.15, 0.1, -0.2, 0.3])
    system.get_input_port().FixValue(context, _x_P(pose))
    assert_allclose(system.get_output_port().Eval(context), pose, atol=1e-12)


def test_cable_visualizer_draws_every_cable_and_spool():
    meshcat = _meshcat()
    system = CableVisualizer(meshcat, SEED)
    context = system.CreateDefaultContext()
    system.GetInputPort("plant_state").FixValue(context, _x_P())
    system.GetInputPort("tensions").FixValue(context, np.r_[0.0, np.full(N - 1, 5.0)])
    system.GetInputPort("spool_state").FixValue(context, np.zeros(2 * N))
    system.ForcedPublish(context)
    for name in SEED.cable_names:
        assert meshcat.HasPath(f"/cables/{name}") and meshcat.HasPath(f"/winches/{name}/drum")


def test_carried_brick_visualizer_shows_the_held_brick():
    meshcat = _meshcat()
    system = CarriedBrickVisualizer(meshcat, 10.0, False, 0.05, np.zeros(3), HeldBrick())
    context = system.CreateDefaultContext()
    system.GetInputPort("plant_state").FixValue(context, _x_P())
    system.GetInputPort("held_brick").FixValue(context, HeldBrick(np.array([0.2, 0.1, 0.05]), RigidTransform()))
    system.ForcedPublish(context)
    assert meshcat.HasPath("/build/carried") and meshcat.HasPath("/build/tool")


BUILDING = CableRobot.preset("building")
B_POSE = np.array([2.0, -1.0, 1.5, 0.0, 0.0, 0.0])


def test_catenary_winches_pull_with_each_cables_catenary_and_keep_it_as_warm_start():
    """The catenary winches' force on the platform is the sum of the cables' end forces (elastic_catenary),
    their tensions are the frame-end ones, and each cable's (H, V) is state."""
    L_ref = inverse_kinematics(BUILDING, BUILDING.home_pose)
    model = WinchModel.from_robot(BUILDING, L_ref, coulomb=False)
    sag = sag_tension_distribution(BUILDING, B_POSE)
    theta0 = (L_ref - sag.unstretched_lengths[0]) / BUILDING.spool_radius
    n = BUILDING.n_cables
    winches = Winches(
        model, torque_limit=BUILDING.torque_max, time_step=2e-3, control_period=2e-3, encoder_counts=0,
        filter_hz=100.0, theta0=theta0, x_P0=_x_P(B_POSE), cable_model="catenary",
    )  # fmt: skip
    context = winches.CreateDefaultContext()
    force = _out(winches, context, "generalized_force")
    total = np.zeros(6)
    tensions_A = []
    for i in range(n):
        B = B_POSE[:3] + BUILDING.platform_anchors[i]
        cat = elastic_catenary(
            BUILDING.frame_anchors[i], B, sag.unstretched_lengths[0, i], model.EA[i], model.weight[i]
        )
        total += np.r_[np.cross(BUILDING.platform_anchors[i], cat.f_B_W), cat.f_B_W]
        tensions_A.append(cat.tension_A)
    assert_allclose(force, total, rtol=1e-9, atol=1e-6)
    weight = BUILDING.mass * 9.81
    assert_allclose(force[5], weight, rtol=1e-6)  # the planned tensions hold the platform up
    assert_allclose(_out(winches, context, "cable_tensions"), tensions_A, rtol=1e-9)
    HV = winches.part("law_state", context.get_discrete_state(winches.state_group).get_value()).reshape(n, 2)
    assert np.all(HV[:, 0] > 0)
    winches.GetInputPort("plant_state").FixValue(context, _x_P(B_POSE))
    winches.GetInputPort("spool_torque").FixValue(context, BUILDING.spool_radius * np.array(tensions_A))
    after = winches.EvalUniquePeriodicDiscreteUpdate(context)
    assert_allclose(winches.part("law_state", after.get_value(winches.state_group)).reshape(n, 2), HV, rtol=1e-9)


def test_ik_system_adds_the_sag_correction():
    model = WinchModel.from_robot(SEED, L_REF, coulomb=False)
    plain, corrected = InverseKinematicsSystem(model), InverseKinematicsSystem(model, corrected=True)
    out = []
    for system in (plain, corrected):
        context = system.CreateDefaultContext()
        system.GetInputPort("desired_pose").FixValue(context, np.r_[HOME, np.zeros(6)])
        system.GetInputPort("feedforward_tensions").FixValue(context, np.full(N, 10.0))
        if system is corrected:
            system.GetInputPort("length_correction").FixValue(context, np.full(N, 1e-3))
        out.append(system.GetOutputPort("spool_state").Eval(context).copy())
    assert_allclose(out[1][:N], out[0][:N] - 1e-3 / SEED.spool_radius)
    assert_allclose(out[1][N:], out[0][N:])
