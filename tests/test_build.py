"""A short build simulated end to end: bricks laid within 1 mm and 1 degree, payload changes, outputs."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr_drake.cli import main
from cdpr_drake.construction import plan_from_dict
from cdpr_drake.construction.sequence import plan_build
from cdpr_drake.diagrams.construction import build_report, simulate_build
from cdpr_drake.jobs.build import CSV_COLUMNS
from cdpr_drake.kinematics import structure_matrix
from cdpr_drake.model.robot import CableRobot

SHORT_PLAN = {
    "name": "short_wall",
    "brick": {"length": 0.040, "width": 0.019, "height": 0.012},
    "mortar_joint": 0.002,
    "supply": [0.19, 0.0],
    "walls": [{"points": [[-0.06, 0.0], [0.06, 0.0]]}],
}


@pytest.fixture(scope="module")
def seed():
    return CableRobot.preset("seed")


@pytest.fixture(scope="module")
def built(seed):
    sequence = plan_build(seed, plan_from_dict(SHORT_PLAN))
    return simulate_build(seed, sequence)


def test_short_build_lays_every_brick_within_targets(seed, built):
    report = build_report(built)
    assert report["bricks_planned"] == report["bricks_placed"] == 7
    assert report["bricks_per_layer"] == [3, 4]
    assert report["placement_error_max_m"] <= 1e-3
    assert report["yaw_error_max_rad"] <= np.radians(1.0)
    assert report["slack_events"] == 0
    assert seed.f_min.min() <= report["min_tension_n"] and report["max_tension_n"] <= seed.f_max.max()
    assert_allclose(report["mortar_length_m"], 0.12)
    assert report["targets"] == dict.fromkeys(report["targets"], True) and len(report["targets"]) == 5  # as the job's
    assert report["violations"] == [] and report["bricks_per_hour"] > 0
    # The laid bricks sit on the floor and on the bed joint (to the simulated errors).
    z = built.placed_pose[:, 2]
    assert_allclose(np.sort(np.unique(np.round(z, 3))), [0.006, 0.020], atol=1e-3)


def _vertical_balance(seed, log, t0, t1):
    """Mean vertical cable pull on the platform over [t0, t1] (N), and the mean g + a_z there (m/s^2).

    The mean of a_z over a window is the change of the platform's vertical speed over it.
    """
    ks = np.flatnonzero((log.t_tension >= t0) & (log.t_tension <= t1))
    pull = float(np.mean([structure_matrix(seed, log.actual_pose[k])[2] @ log.tensions[k] for k in ks]))
    vz = np.gradient(log.actual_pose[:, 2], log.t)
    return pull, 9.81 + (vz[ks[-1]] - vz[ks[0]]) / (log.t[ks[-1]] - log.t[ks[0]])


def test_the_plant_carries_the_brick_between_pick_and_release(seed, built):
    # Newton along z over a window: the cables' mean pull is (m + m_brick)(g + mean a_z),
    # with the brick between its pick and its release only.
    seq = built.sequence
    for k in (1, 4):
        m_brick = seq.payload.mass[k]
        gripping, g_grip = _vertical_balance(seed, built.log, seq.pick_times[k] - 0.25, seq.pick_times[k] - 0.01)
        holding, g_hold = _vertical_balance(seed, built.log, seq.release_times[k] - 0.3, seq.release_times[k] - 0.01)
        # 3 %: the tensions logged are the cables' elastic and damping forces from the state; over
        # a quarter second at rest they balance the weight to within 2 % (0.05 N) in these runs.
        assert_allclose(gripping, seed.mass * g_grip, rtol=0.03)
        assert_allclose(holding, (seed.mass + m_brick) * g_hold, rtol=0.03)
        assert abs(holding - seed.mass * g_hold) > 0.5 * m_brick * 9.81  # the brick's weight is really there


def test_laid_bricks_and_beads_are_drawn_in_meshcat(seed):
    from pydrake.geometry import Meshcat

    from cdpr_drake.systems.bricks import brick_path

    meshcat = Meshcat()
    tiny = plan_from_dict({**SHORT_PLAN, "walls": [{"points": [[-0.04, 0.0], [0.04, 0.0]]}]})
    result = simulate_build(seed, plan_build(seed, tiny), meshcat=meshcat, record=True)
    for b in result.sequence.bricks:
        assert meshcat.HasPath(brick_path(b.layer, b.index))
    assert meshcat.HasPath("/build/mortar") and meshcat.HasPath("/build/carried") and meshcat.HasPath("/build/feeder")


@pytest.mark.slow
def test_build_command_writes_the_results(tmp_path):
    plan_file = tmp_path / "short.yaml"
    plan_file.write_text(json.dumps({**SHORT_PLAN, "walls": [{"points": [[-0.04, 0.0], [0.04, 0.0]]}]}))
    out = tmp_path / "out"
    assert main(["build", "--plan", str(plan_file), "--layers", "2", "--out", str(out)]) == 0
    with open(out / "bricks.csv") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS

    def refuse(constant):
        raise ValueError(f"not strict JSON: {constant}")

    report = json.loads((out / "build_report.json").read_text(), parse_constant=refuse)
    assert len(rows) - 1 == report["bricks_planned"] == sum(report["bricks_per_layer"])
    assert report["violations"] == [] and report["interrupted"] is False
    assert report["mortar_laid_m"] == pytest.approx(report["mortar_length_m"])
    for key in (
        "bricks_planned",
        "bricks_placed",
        "bricks_per_layer",
        "mortar_length_m",
        "placement_error_rms_m",
        "placement_error_max_m",
        "yaw_error_max_rad",
        "slack_events",
        "min_tension_n",
        "max_tension_n",
        "sim_seconds",
        "wall_seconds",
    ):
        assert key in report, key
    planned = np.array([[float(v) for v in r[2:6]] for r in rows[1:]])
    simulated = np.array([[float(v) for v in r[6:10]] for r in rows[1:]])
    assert np.linalg.norm(planned[:, :3] - simulated[:, :3], axis=1).max() == pytest.approx(
        report["placement_error_max_m"]
    )
    for name in ("build_layers.png", "placement_errors.png", "tensions.png", "recording.html"):
        assert (out / name).stat().st_size > 10_000


def test_build_command_reports_an_unreachable_wall(tmp_path, capsys):
    plan_file = tmp_path / "far.yaml"
    plan_file.write_text(json.dumps({**SHORT_PLAN, "walls": [{"points": [[-0.06, 0.2], [0.06, 0.2]]}]}))
    assert main(["build", "--plan", str(plan_file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "wall 0 point 0 (-0.0600, 0.2000) m is outside" in err[0]
