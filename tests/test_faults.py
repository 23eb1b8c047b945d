"""Fault injection: each fault kind is detected on its cable within its stated time, and the robot stops."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common import RandomGenerator

from cdpr_drake import CableRobot
from cdpr_drake.diagrams import LoopOptions, build_diagram, make_simulator, run
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.settings.fault_schedule import Fault, FaultError, FaultSchedule

SEED = CableRobot.preset("seed")
TRAJ = default_trajectory(SEED, duration=2.0, hold=0.3)


def _run(fault: Fault, seed: int = 0):
    # A fixed generator: a RandomSource's default seed comes from a process-wide counter, so without one
    # the noise would depend on how many stations earlier tests built.
    station = build_diagram(SEED, TRAJ, None, LoopOptions(faults=FaultSchedule((fault,))))
    return run(station, t_final=2.3, simulator=make_simulator(station, RandomGenerator(seed))).metrics


@pytest.mark.parametrize(
    "fault, within",
    [
        (Fault("cable_break", 0, 1.2), 0.05),
        (Fault("winch_saturation", 2, 1.2, 0.01), 0.1),  # below the ~0.03 N m this winch needs then
        (Fault("encoder_slip", 3, 1.2, 0.1), 0.002),
        (Fault("encoder_noise", 5, 1.2, 0.01), 0.06),
    ],
    ids=lambda v: v.kind if isinstance(v, Fault) else str(v),
)
def test_fault_is_detected_on_its_cable_and_the_supervisor_stops(fault, within):
    m = _run(fault)
    first = min(m["faults_detected"], key=lambda d: d["time_s"])
    # Noise of 10 mrad has samples of 4 sigma: the detector may call the first of them a slip (1 of 6
    # unseeded draws tried, 0 of 8 seeded ones); either way an encoder fault on the right cable, a stop.
    kinds = ("encoder_noise", "encoder_slip") if fault.kind == "encoder_noise" else (fault.kind,)
    assert first["kind"] in kinds and first["cable"] == SEED.cable_names[fault.cable]
    assert 0 <= first["time_s"] - fault.time <= within
    if fault.kind != "encoder_noise":
        injected = m["faults_injected"][0]
        assert injected["detected"] and 0 <= injected["detection_delay_s"] <= within
    assert m["supervisor_stopped_at_s"] == pytest.approx(first["time_s"], abs=2e-3)
    assert np.isfinite(m["final_state"]["speed_mps"])


def test_no_fault_no_alarm():
    m = run(build_diagram(SEED, TRAJ, None, LoopOptions(faults=FaultSchedule(()))), t_final=2.3).metrics
    assert m["faults_detected"] == [] and m["supervisor_stopped_at_s"] is None
    assert m["rms_position_error_m"] < 0.5e-3


def test_broken_cable_carries_no_tension_in_the_log():
    m = run(
        build_diagram(SEED, TRAJ, None, LoopOptions(faults=FaultSchedule((Fault("cable_break", 1, 1.0),)))), t_final=1.5
    )
    # A logged tension is the one that acted over the cable step ending at the sample: zero once the
    # cable has broken before that step began.
    after = m.t_tension > 1.0
    assert np.all(m.tensions[after, 1] == 0.0) and np.all(m.tensions[~after, 1] > 0.0)


def test_bad_faults_are_rejected():
    with pytest.raises(FaultError, match="unknown"):
        Fault("gremlins", 0, 1.0)
    with pytest.raises(FaultError, match="cable 9"):
        build_diagram(SEED, TRAJ, None, LoopOptions(faults=FaultSchedule((Fault("cable_break", 9, 1.0),))))


def test_supervisor_lowers_the_platform_when_the_remaining_cables_cannot_hold_it():
    traj = default_trajectory(SEED)
    log = run(
        build_diagram(SEED, traj, None, LoopOptions(faults=FaultSchedule((Fault("cable_break", 5, 2.5),)))), t_final=5.5
    )
    m = log.metrics
    assert m["faults_injected"][0]["static_hold_feasible"] is False
    assert m["supervisor_action"] == "lower"
    stop = np.searchsorted(log.t, m["supervisor_stopped_at_s"])
    assert log.actual_pose[stop, 2] - log.actual_pose[-1, 2] > 0.02  # lowered by 10 mm/s for ~3 s


def test_supervisor_holds_when_the_remaining_cables_can():
    m = run(
        build_diagram(
            SEED, default_trajectory(SEED), None, LoopOptions(faults=FaultSchedule((Fault("cable_break", 0, 1.5),)))
        ),
        t_final=3.0,
    ).metrics
    assert m["faults_injected"][0]["static_hold_feasible"] is True and m["supervisor_action"] == "hold"
    assert m["final_state"]["speed_mps"] < 5e-3


@pytest.mark.parametrize("cable, value", [(0, 0.05), (3, -0.2), (6, 1.0)])
def test_an_encoder_slip_raises_no_alarm_on_other_cables_and_alarms_come_in_time_order(cable, value):
    m = _run(Fault("encoder_slip", cable, 1.2, value))
    detected = m["faults_detected"]
    assert [d["time_s"] for d in detected] == sorted(d["time_s"] for d in detected)
    assert detected[0]["kind"] == "encoder_slip" and detected[0]["cable"] == SEED.cable_names[cable]
    others = [d for d in detected if d["cable"] != SEED.cable_names[cable]]
    assert not others, others
