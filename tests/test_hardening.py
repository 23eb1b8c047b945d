"""What a new user hits (issue 14): each class of bad input gets one clear error; nothing is silently wrong."""

from __future__ import annotations

import io
import json
import math
import os
import re
import time

import numpy as np
import pytest

from cdpr_drake.cli import main
from cdpr_drake.common import input_checks, interrupts
from cdpr_drake.common.errors import CdprError, PlanError, RobotFileError, StaticsError, TrajectoryError
from cdpr_drake.common.files import finite_or_none, write_json_atomic
from cdpr_drake.construction import load_plan, plan_from_dict
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.waypoints import load_waypoints
from cdpr_drake.settings.fault_schedule import Fault, FaultSchedule
from cdpr_drake.settings.simulation import ConfigError, default_settings, load_config
from cdpr_drake.statics import tension_distribution

SEED = CableRobot.preset("seed")
WAYPOINTS = "waypoints:\n  - {xyz: [0.0, 0.0, 0.15]}\n  - {xyz: [0.02, 0.0, 0.15], duration: %s}\n"


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


# ------------------------------------------------------------ the YAML layer
@pytest.mark.parametrize(
    "text, match",
    [
        ("a: 1\nb: 2\na: 3\n", "key 'a' appears twice"),
        ("a: " + "[" * 500 + "]" * 500, "nested deeper than 32"),
        ("a: &a [1,1,1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
         "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d,*d]\n"
         "f: [*e,*e,*e,*e,*e,*e,*e,*e,*e,*e]\n", "aliases are expanded"),
        ("a: !!python/object/apply:os.system ['true']\n", "not valid YAML"),
    ],
)  # fmt: skip
def test_the_yaml_loader_refuses_what_pyyaml_accepts_or_chokes_on(text, match):
    t0 = time.perf_counter()
    with pytest.raises(CdprError, match=match):
        input_checks.parse_yaml(text, "f.yaml", CdprError)
    assert time.perf_counter() - t0 < 2.0


def test_yaml_1_2_floats_are_numbers_and_quoted_numbers_are_not():
    assert input_checks.parse_yaml("a: 1e-3\nb: -.5\nc: 2\n", "f", CdprError) == {"a": 1e-3, "b": -0.5, "c": 2}
    with pytest.raises(ConfigError, match="expected a number, got '0.1'"):
        from cdpr_drake.settings.simulation import config_from_dict

        config_from_dict(input_checks.parse_yaml('plant: {ea_error: "0.1"}\n', "f", ConfigError))


def test_non_utf8_bytes_name_their_offset(tmp_path):
    path = tmp_path / "plan.yaml"
    path.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(PlanError, match=r"not UTF-8 text \(byte 9 is 0xe9\)"):
        load_plan(str(path))


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("mass", "true", "field 'mass': expected numbers, got True"),
        ("mass", "1e300", r"field 'mass': 1e\+300 kg is out of range \[0, 1e\+06\] kg"),
        ("mass", "1" + "0" * 400, "an integer of 401 digits"),
        ("cable_names", "5", "field 'cable_names': expected a list of 8 names, got 5"),
        ("f_max", "[60, 60, 60, 60, 60, 60, 60, .nan]", "non-finite"),
    ],
)
def test_robot_fields_are_typed_and_ranged(tmp_path, field, value, match):
    text, count = re.subn(rf"^{field}: .*$", f"{field}: {value}", SEED.to_yaml(), flags=re.MULTILINE)
    assert count == 1
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(RobotFileError, match=match) as info:
        CableRobot.from_yaml(str(path))
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


@pytest.mark.parametrize(
    "text, match",
    [
        ('feedforward: "maybe"\n', "field 'feedforward': expected true or false, got 'maybe'"),
        ("pid: {kp: true}\n", "field 'pid.kp': expected a number, a list of numbers or \"auto\", got True"),
        ("control_period: 1e400\n", "field 'control_period': expected a finite number"),
        ("control_period: 100.0\n", r"out of range \[1e-05, 1\] s"),
        ("encoders: {counts: 4096.5}\n", "expected a whole number"),
    ],
)
def test_settings_are_typed_and_ranged(tmp_path, text, match):
    path = tmp_path / "config.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_config(str(path))


def test_caspr_magnitudes_and_inertia_reference_are_checked(tmp_path):
    from cdpr_drake.model.presets import SHIPPED_CASPR_DIR

    folder = os.path.join(SHIPPED_CASPR_DIR, "IPAnema_2")
    bodies = open(os.path.join(folder, "IPAnema_2_bodies.xml")).read()
    cables = os.path.join(folder, "IPAnema_2_cables.xml")
    for change, match in (
        (lambda s: re.sub(r"<mass>[^<]*</mass>", "<mass>1e308</mass>", s), "field 'mass': 1e\\+308 kg is out of range"),
        (lambda s: re.sub(r'<inertia ref="\w+"', '<inertia ref="centre"', s), "inertia ref 'centre' is not supported"),
        (lambda s: s.replace('encoding="utf-8"', 'encoding="klingon"', 1) if "encoding" in s else
            '<?xml version="1.0" encoding="klingon"?>' + s, "cannot be decoded|not valid XML"),
    ):  # fmt: skip
        path = tmp_path / "bodies.xml"
        path.write_text(change(bodies))
        with pytest.raises(RobotFileError, match=match):
            CableRobot.from_caspr(str(path), cables)


# ------------------------------------------------------------ sizes and hangs
def test_huge_waypoint_durations_are_refused_before_drake(tmp_path):
    path = tmp_path / "w.yaml"
    for duration, match in (("1.0e+300", "out of range"), ("1.0e+15", "out of range"), ("1.0e-9", "out of range")):
        path.write_text(WAYPOINTS % duration)
        with pytest.raises(TrajectoryError, match=match):
            load_waypoints(str(path))


def test_through_waypoint_with_a_huge_duration_cannot_reach_drake(tmp_path, capsys):
    path = tmp_path / "w.yaml"
    path.write_text(
        "mode: through\nspace: task\nwaypoints:\n  - {xyz: [0, 0, 0.15]}\n"
        "  - {xyz: [0.02, 0, 0.15], duration: 1.0e+300}\n  - {xyz: [0, 0, 0.15], duration: 1.0}\n"
    )
    assert main(["trajectory", "--waypoints", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "duration" in _one_error_line(capsys)


def test_a_400_digit_layer_count_is_refused_at_once(tmp_path):
    path = tmp_path / "plan.yaml"
    text = open("examples/plan_house.yaml").read().replace("layers: 2", "layers: 1" + "0" * 400)
    path.write_text(text)
    t0 = time.perf_counter()
    with pytest.raises(PlanError, match="layers: an integer of 401 digits is out of range") as info:
        load_plan(str(path))
    assert time.perf_counter() - t0 < 1.0 and len(str(info.value)) < 200


def test_wall_checks_scale_to_a_20000_vertex_polyline():
    # A staircase of 20,000 right-angle corners, 50 mm steps: a valid plan, checked by a sweep.
    k = np.arange(10_001)
    pts = np.empty((20_001, 2))
    pts[0::2] = np.c_[0.05 * k, 0.05 * k]
    pts[1::2] = np.c_[0.05 * (k[:-1] + 1), 0.05 * k[:-1]]
    data = {
        "brick": {"length": 0.040, "width": 0.019, "height": 0.012},
        "mortar_joint": 0.002,
        "layers": 1,
        "walls": [{"points": pts.tolist()}],
    }
    t0 = time.perf_counter()
    plan = plan_from_dict(data)
    assert len(plan.segments) == 20_000 and time.perf_counter() - t0 < 30.0
    crossing = {**data, "walls": [*data["walls"], {"points": [[0.3, 0.0], [0.3, 0.6]]}]}
    with pytest.raises(PlanError, match="cross"):
        plan_from_dict(crossing)


def test_trajectory_samples_are_bounded():
    from cdpr_drake.planning.trajectories import Waypoint, sample_times, task_space_path

    traj = task_space_path(SEED, [Waypoint(SEED.home_pose, 0.0), Waypoint(SEED.home_pose + [0.01, 0, 0, 0, 0, 0], 9e5)])
    with pytest.raises(TrajectoryError, match="more than 2e\\+06 samples"):
        sample_times(traj, 100.0)


# ------------------------------------------------------------ Python API
@pytest.mark.parametrize(
    "kwargs",
    [
        {"applied_wrench": [math.nan] * 6},
        {"payload_mass": math.nan},
        {"payload_mass": True},
        {"p_PoPayload_P": [math.nan, 0, 0]},
        {"twist": [math.nan] * 6, "acceleration": np.zeros(6)},
        {"acceleration": [0, 0, 0, 0, 0, math.inf]},
        {"f_min": math.nan},
        {"f_max": [math.nan] * 8},
        {"wrench": [0, 0, math.nan, 0, 0, 0]},
        {"applied_wrench": [0, 0, 1e300, 0, 0, 0]},
    ],
)
@pytest.mark.parametrize("method", ["qp", "linprog", "closed_form", "improved_closed_form"])
def test_tension_distribution_refuses_non_finite_input_instead_of_aborting_in_drake(kwargs, method):
    with pytest.raises(StaticsError):
        tension_distribution(SEED, SEED.home_pose, method=method, **kwargs)


def test_faults_are_validated_and_must_fall_inside_the_run():
    for kind, value in (("winch_saturation", math.inf), ("encoder_slip", math.nan), ("encoder_noise", 0.0)):
        with pytest.raises(CdprError, match=f"fault {kind}: value"):
            Fault(kind, 0, 1.0, value)
    with pytest.raises(CdprError, match="the run ends at 4.5 s"):
        FaultSchedule((Fault("cable_break", 0, 9.0),)).check(8, t_end=4.5)


# ------------------------------------------------------------ the CLI
def test_verbose_before_the_command_works_and_keeps_the_exit_status(tmp_path, capsys):
    bad = tmp_path / "robot.yaml"
    bad.write_text("frame_anchors: 5\n")
    assert main(["--verbose", "info", "--robot", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("error: ")
    assert main(["info", "--robot", str(bad)]) == 2
    _one_error_line(capsys)


def test_a_mistyped_preset_names_the_presets(capsys):
    assert main(["info", "--robot", "sed"]) == 2
    line = _one_error_line(capsys)
    assert "seed, seed_crossed, ipanema2" in line and "did you mean 'seed'?" in line


def test_ipanema2_is_shipped_with_its_licence(monkeypatch, tmp_path):
    monkeypatch.setenv("CDPR_CASPR_DIR", str(tmp_path))  # no reference models anywhere
    robot = CableRobot.preset("ipanema2")
    assert robot.n_cables == 8
    from cdpr_drake.model.presets import SHIPPED_CASPR_DIR

    assert "BSD 3-Clause" in open(os.path.join(SHIPPED_CASPR_DIR, "LICENSE")).read()


def test_shipped_caspr_files_are_the_reference_ones(caspr_dir):
    from cdpr_drake.model.presets import SHIPPED_CASPR_DIR

    for name in ("IPAnema_2_bodies.xml", "IPAnema_2_cables.xml"):
        shipped = open(os.path.join(SHIPPED_CASPR_DIR, "IPAnema_2", name), "rb").read()
        assert shipped == open(os.path.join(caspr_dir, "IPAnema_2", name), "rb").read()


@pytest.mark.parametrize("command", ["simulate", "build", "workspace", "trajectory", "calibrate"])
def test_an_output_path_that_is_a_file_is_refused_before_any_work(tmp_path, capsys, command):
    taken = tmp_path / "taken"
    taken.write_text("keep me")
    extra = {
        "trajectory": ["--waypoints", "examples/waypoints_paper.yaml"],
        "calibrate": ["--simulate"],
    }.get(command, [])
    t0 = time.perf_counter()
    assert main([command, *extra, "--out", str(taken)]) == 2
    assert "is a file, not a folder" in _one_error_line(capsys)
    assert time.perf_counter() - t0 < 5.0 and taken.read_text() == "keep me"
    assert main([command, *extra, "--out", str(taken / "sub")]) == 2
    assert "a file, not a folder" in _one_error_line(capsys)


def test_export_to_a_folder_is_refused(tmp_path, capsys):
    assert main(["export", "--out", str(tmp_path)]) == 2
    assert "is a folder" in _one_error_line(capsys)


@pytest.mark.parametrize(
    "spec, match",
    [
        ("winch_saturation:top_pp:1.5:inf", "finite"),
        ("encoder_slip:top_pp:1.5:nan", "finite"),
        ("cable_break:top_pp:99", "the run ends at"),
        ("cable_break:top_pp:1" + "0" * 300, "out of range"),
    ],
)
def test_bad_fault_specs_are_one_error_line(tmp_path, capsys, spec, match):
    assert main(["simulate", "--fault", spec, "--out", str(tmp_path / "o")]) == 2
    line = _one_error_line(capsys)
    assert re.search(match, line) and len(line) < 300


@pytest.mark.slow
def test_the_paper_s_cable_space_example_exits_non_zero_unless_allowed(tmp_path, capsys):
    example = "examples/waypoints_paper_cable_space.yaml"
    assert main(["trajectory", "--waypoints", example, "--rate", "50", "--out", str(tmp_path / "t")]) == 1
    assert "NOT feasible" in capsys.readouterr().out
    args = ["simulate", "--waypoints", example, "--out", str(tmp_path / "s")]
    assert main(args) == 2  # the pre-run check refuses it, as trajectory does
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "breaks the robot's limits, so it is not simulated" in err and "slack" in err
    assert not (tmp_path / "s" / "metrics.json").exists()
    assert main([*args, "--allow-violations"]) == 0  # simulated anyway: it goes slack, and that is accepted
    out = capsys.readouterr().out
    assert "LIMITS VIOLATED" in out and "slack events" in out
    assert "limits a run must hold: no slack cable, tension <= f_max 60 N" in out and "BROKEN: exit 1" in out
    metrics = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert metrics["violations"] and metrics["slack_events"] > 0


def test_the_exit_rule_is_the_same_in_the_help_the_summary_and_the_docs(capsys):
    """Issue 28: the default run dips below f_min and exits 0; help, summary and docs say why, alike."""
    from cdpr_drake.jobs.simulate import exit_rule

    rule = "no slack cable, tension <= f_max"
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert rule in help_text and "A dip below f_min with every cable taut is noted, not a failure" in help_text
    robot = CableRobot.preset("seed")
    held = {"violations": [], "tracking_tolerance_m": 8.7e-4}
    assert exit_rule(held, robot).startswith(f"limits a run must hold: {rule} 60 N, position error <= 0.87 mm")
    assert "(all held: exit 0;" in exit_rule(held, robot)
    assert "BROKEN: exit 1" in exit_rule({**held, "violations": ["1 slack events"]}, robot)
    docs = open(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "simulation.md"))
    text = " ".join(docs.read().split())
    docs.close()
    assert "no slack cable, tension <= f_max, position error <= the tracking tolerance" in text
    assert "a dip below it with every cable taut is noted, not a failure" in text


def test_the_help_examples_work(tmp_path):
    assert main(["simulate", "--waypoints", "examples/waypoints_paper.yaml", "--out", str(tmp_path / "p")]) == 0
    assert main(["trajectory", "--waypoints", "examples/waypoints_tour.yaml", "--out", str(tmp_path / "t")]) == 0


def test_an_empty_workspace_is_said(tmp_path, capsys):
    args = ["workspace", "--orientation", "0,0,5", "--resolution", "8", "--out", str(tmp_path / "w")]
    assert main(args) == 0
    assert "warning: the workspace is empty" in capsys.readouterr().err
    assert main([*args[:-1], str(tmp_path / "w2"), "--robot", "seed_crossed"]) == 0
    assert "empty" not in capsys.readouterr().err


# ------------------------------------------------------------ outputs
def test_json_outputs_are_strict(tmp_path):
    data = {"a": math.inf, "b": [np.float64("nan"), 1.5], "c": np.int64(3), "d": np.bool_(True)}
    assert finite_or_none(data) == {"a": None, "b": [None, 1.5], "c": 3, "d": True}
    write_json_atomic(str(tmp_path / "x.json"), data)

    def refuse(name):
        raise ValueError(name)

    assert json.loads((tmp_path / "x.json").read_text(), parse_constant=refuse)["a"] is None


def test_sdformat_boxes_have_three_sizes():
    from cdpr_drake.model.sdformat import robot_to_sdformat

    sizes = re.findall(
        r"<size>([^<]*)</size>", robot_to_sdformat(SEED.replace(cable_names=[f'c"{i}<' for i in range(8)]))
    )
    assert sizes and all(len(s.split()) == 3 for s in sizes)


def test_plots_use_unique_temporary_names(tmp_path):
    import threading

    import matplotlib.pyplot as plt

    from cdpr_drake.views.plots import save_figure

    errors = []

    def save():
        try:
            fig, ax = plt.subplots()
            ax.plot([0, 1])
            save_figure(fig, str(tmp_path / "same.png"))
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    threads = [threading.Thread(target=save) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and os.listdir(tmp_path) == ["same.png"]


def test_segment_reduce_gives_the_worst_of_each_part():
    from cdpr_drake.views.plots import segment_reduce

    t = np.arange(10.0)
    v = np.c_[t, -t]
    edges = np.array([0.0, 4.0, 10.0])
    assert segment_reduce(t, v, edges, "max").tolist() == [[3, 0], [9, -4]]
    assert segment_reduce(t, v, edges, "min").tolist() == [[0, -3], [4, -9]]
    assert segment_reduce(t, v[:, 0], edges, "rms")[0, 0] == pytest.approx(np.sqrt(np.mean(np.arange(4.0) ** 2)))


def test_the_progress_bar_stops_where_the_work_stopped():
    from cdpr_drake.common.progress import ProgressBar

    stream = io.StringIO()
    bar = ProgressBar("work", stream=stream, force=True)
    bar(0.3)
    bar.close()
    assert " 30%" in stream.getvalue() and "100%" not in stream.getvalue()


def test_a_signal_while_outputs_are_written_waits_for_the_set(tmp_path):
    import signal

    interrupts.install()
    try:
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            (tmp_path / "written").write_text("complete")
        assert interrupts.received() == signal.SIGTERM and interrupts.exit_code() == 143
        assert (tmp_path / "written").read_text() == "complete"
    finally:
        for s in interrupts.SIGNALS:
            signal.signal(s, signal.default_int_handler if s == signal.SIGINT else signal.SIG_DFL)


def test_cable_names_may_be_any_sequence_of_strings_but_not_numbers():
    names = np.array(SEED.cable_names)
    assert SEED.replace(cable_names=names).cable_names == SEED.cable_names
    assert all(type(n) is str for n in SEED.replace(cable_names=names).cable_names)
    with pytest.raises(CdprError, match="expected a name"):
        SEED.replace(cable_names=list(range(8)))
    with pytest.raises(CdprError, match="expected a list of 8 names"):
        SEED.replace(cable_names="abcdefgh")


def test_export_to_an_empty_name_is_refused(capsys):
    assert main(["export", "--out", ""]) == 2
    assert "an empty file name" in _one_error_line(capsys)


@pytest.mark.parametrize("digit", ["²", "⁰", "١"])
def test_a_fault_cable_index_is_ascii_digits_only(digit):
    from cdpr_drake.jobs.simulate import parse_faults

    with pytest.raises(CdprError, match="no cable"):
        parse_faults([f"cable_break:{digit}:0.1"], CableRobot.preset("seed"))


@pytest.mark.parametrize(
    "L0, EA, w", [(np.inf, 1.0, 10.0), (1.0, np.inf, 10.0), (1.0, 1e5, np.inf), (np.nan, 1e5, 1.0)]
)
def test_a_non_finite_catenary_input_is_named_not_converged(L0, EA, w):
    from cdpr_drake.cables.catenary import elastic_catenary
    from cdpr_drake.common.errors import CableModelError

    with pytest.raises(
        CableModelError, match=r"elastic_catenary: (unstretched_length|EA|weight_per_length): expected a finite"
    ):
        elastic_catenary([0, 0, 1], [1, 0, 0], L0, EA, w)


def test_extreme_finite_catenary_inputs_never_claim_convergence_with_nan_forces():
    from cdpr_drake.cables.catenary import elastic_catenary
    from cdpr_drake.common.errors import CableModelError

    for L0, EA, w, warm in [(1.5, 1e-308, 10.0, None), (1.5, 1e5, 1e300, None), (1.5, 1e5, 1.0, (1e300, 1e300))]:
        try:
            result = elastic_catenary([0, 0, 1], [1, 0, 0], L0, EA, w, warm)
        except CableModelError as e:  # beyond the robot file's ranges (w <= 1e4 N/m, |H|, |V| <= 1e12 N)
            assert "out of range" in str(e)
            continue
        finite = np.all(np.isfinite(result.f_A_W)) and np.all(np.isfinite(result.f_B_W))
        assert finite or not result.converged


def _listening(port: int) -> set[str]:
    """The local addresses (hex, as /proc/net/tcp* gives them) listening on ``port``."""
    found = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(name):
            continue
        with open(name) as f:
            for line in f.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                address, hex_port = local.rsplit(":", 1)
                if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                    found.add(address)
    return found


@pytest.mark.subprocess
def test_the_local_sweep_cluster_dashboard_listens_on_loopback_only():
    from urllib.parse import urlparse

    from cdpr_drake.experiments.runner import local_cluster

    if not os.path.exists("/proc/net/tcp"):
        pytest.skip("no /proc/net/tcp to list the listening sockets")
    cluster = local_cluster(1)
    try:
        port = urlparse(cluster.dashboard_link).port
        addresses = _listening(port)
        assert addresses and addresses <= {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1, ::1
    finally:
        cluster.close()


@pytest.mark.parametrize(
    "text", ['control_period: "０.００１"\n', 'control_period: "0.001"\n', 'pid: {kp: "５５５５５"}\n']
)
def test_a_quoted_or_full_width_number_in_settings_is_refused_as_in_robot_files(tmp_path, text):
    path = tmp_path / "settings.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match="expected a number"):
        load_config(str(path))


@pytest.mark.parametrize(
    "args, match",
    [(["calibrate", "--data", ""], "--data: an empty path"), (["build", "--plan", " "], "--plan: an empty path")],
)
def test_an_empty_path_is_a_mistake_not_the_default(tmp_path, capsys, args, match):
    """calibrate --data "" ran a simulated calibration, build --plan "" built the default house."""
    assert main([*args, "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip().startswith(f"error: {match}")
    assert not (tmp_path / "o").exists()


def test_the_robot_option_lists_every_preset(capsys):
    from cdpr_drake.model.presets import PRESETS

    with pytest.raises(SystemExit):
        main(["info", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"a preset ({', '.join(PRESETS)})" in text


@pytest.mark.parametrize("field, value", [("cable_EA", 1.0e12), ("cable_damping", 1.0e9)])
def test_cable_fields_at_the_top_of_their_range_are_refused_before_the_run(field, value):
    """The outside test's "Detected NaN in applied generalized force input port" on the seed robot: no
    cable step keeps such a cable stable, and the run is refused with that line before it starts."""
    from cdpr_drake.common.errors import ConfigError
    from cdpr_drake.diagrams import build_diagram
    from cdpr_drake.planning.trajectories import default_trajectory

    robot = CableRobot.preset("seed").replace(**{field: value})
    with pytest.raises(ConfigError, match="no cable step keeps this robot's cables and spools stable"):
        build_diagram(robot, default_trajectory(robot))


def test_a_huge_robot_file_is_refused_unread_and_a_dense_one_at_its_value_cap(tmp_path):
    """A 14 MB robot file of one list took 294 s and 4.9 GB before it was refused."""
    import time

    big = tmp_path / "big.yaml"
    big.write_text("frame_anchors: [" + ", ".join(["1.0"] * 400_000) + "]\n")  # 2 MB
    t0 = time.perf_counter()
    with pytest.raises(CdprError, match=r"larger than 1 MiB; not a file of this kind"):
        CableRobot.from_yaml(str(big))
    dense = tmp_path / "dense.yaml"
    dense.write_text("frame_anchors: [" + ",".join(["1"] * 450_000) + "]\n")  # 0.9 MB of values
    with pytest.raises(CdprError, match=r"holds more than 20000 values \(at line 1\)"):
        CableRobot.from_yaml(str(dense))
    assert time.perf_counter() - t0 < 20.0  # ~1 s here; 20 s leaves room for a loaded machine


@pytest.mark.parametrize(
    "spec", ["cable_break:0:nan", "cable_break:0:１", "cable_slip:0:0.5:inf", "cable_break:0:0.1_0"]
)
def test_a_fault_time_or_value_that_is_not_a_finite_ascii_number_is_refused(spec):
    """float() took "nan", "１" and "0.1_0"; the fault spec follows the one rule for numbers in text."""
    from cdpr_drake.jobs.simulate import parse_faults

    with pytest.raises(CdprError, match="TIME and VALUE must be finite numbers in ASCII digits"):
        parse_faults([spec], CableRobot.preset("seed"))


@pytest.mark.parametrize("t_final, says", [("0", "out of range"), ("-1", "out of range"), (".nan", "finite")])
def test_a_scenario_whose_t_final_no_run_can_reach_is_one_error(tmp_path, capsys, t_final, says):
    """t_final 0 divided by zero in the run's progress, -1 and .nan reached Drake's AdvanceTo (SystemExit):
    now build_diagram refuses them before anything is built or written."""
    moves = tmp_path / "w.yaml"
    moves.write_text("space: task\nwaypoints:\n  - {xyz: [0, 0, 0.15]}\n  - {xyz: [0.01, 0, 0.15], duration: 0.2}\n")
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"robot: seed\nwaypoints: w.yaml\nt_final: {t_final}\n")
    assert main(["simulate", "--scenario", str(scenario), "--out", str(tmp_path / "out")]) == 2
    line = _one_error_line(capsys)
    assert "t_final" in line and says in line
    assert not (tmp_path / "out").exists()


def test_an_empty_scenario_is_every_default(tmp_path):
    """An empty scenario file (or one of comments) said "expected str, bytes or os.PathLike object"."""
    from cdpr_drake.jobs.simulate import scenario_robot
    from cdpr_drake.settings.scenario import load_scenario

    for text in ("", "# nothing here\n"):
        path = tmp_path / "empty.yaml"
        path.write_text(text)
        scenario = load_scenario(str(path))
        assert scenario.robot == "" and scenario.waypoints == "" and scenario.t_final is None
        assert scenario_robot(scenario).name == "seed"  # no robot named: the seed


def test_a_file_that_is_no_mapping_is_not_echoed(tmp_path, capsys):
    """A waypoints file of plain text (say /etc/passwd) was quoted in the error; now only its size is."""
    secret = tmp_path / "passwd"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n")
    assert main(["trajectory", "--waypoints", str(secret), "--out", str(tmp_path / "out")]) == 2
    line = _one_error_line(capsys)
    assert "expected a mapping" in line and "root:x" not in line and "text of 79 characters" in line


@pytest.mark.parametrize("text", ["０,０,５", "٣,0,0", "1_0,0,0", "1,2", "1,2,3,4", "nan,0,0", "1e999,0,0"])
def test_an_orientation_in_other_than_ascii_digits_is_refused(tmp_path, capsys, text):
    assert main(["workspace", "--orientation", text, "--out", str(tmp_path / "out")]) == 2
    assert "--orientation" in _one_error_line(capsys)


def test_a_run_expected_past_an_hour_is_refused_before_any_work_unless_asked_for(tmp_path, capsys):
    """A scenario t_final of 1e5 s is 1e8 control ticks, about 4 h here: one line, at once (issue 43)."""
    import time

    from cdpr_drake import cli

    scenario = tmp_path / "long.yaml"
    scenario.write_text("t_final: 1.0e+5\n")
    t0 = time.perf_counter()
    assert cli.main(["simulate", "--scenario", str(scenario), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "runs over an hour are refused unless asked for: --long" in err and err.count("\n") == 1
    assert time.perf_counter() - t0 < 10.0
    scenario.write_text("t_final: 1.0e+9\n")
    assert cli.main(["simulate", "--scenario", str(scenario), "--out", str(tmp_path / "o")]) == 2
    assert "field 't_final': 1e+09 s is out of range (0, 1e+06] s" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "field"), [("control_period: 1e-9\n", "control_period"), ("time_step: 1e-9\n", "time_step")]
)
def test_a_period_no_run_could_finish_is_out_of_range(tmp_path, text, field):
    path = tmp_path / "config.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"field '{field}': 1e-09 s is out of range"):
        load_config(str(path))


def _library_calls():
    import cdpr_drake as c
    from cdpr_drake.calibration import calibrate_self
    from cdpr_drake.diagrams import build_diagram, run
    from cdpr_drake.planning.trajectories import default_trajectory, task_space_path
    from cdpr_drake.statics import tension_distribution

    seed = CableRobot.preset("seed")
    pose, plan = seed.home_pose, default_trajectory(seed, duration=0.5, hold=0.1)
    return {
        "inverse_kinematics": lambda bad: c.inverse_kinematics(bad, pose),
        "forward_kinematics": lambda bad: c.forward_kinematics(bad, np.full(8, 0.3)),
        "jacobian": lambda bad: c.jacobian(bad, pose),
        "structure_matrix": lambda bad: c.structure_matrix(bad, pose),
        "tension_distribution": lambda bad: tension_distribution(bad, pose),
        "default_trajectory": lambda bad: default_trajectory(bad),
        "task_space_path": lambda bad: task_space_path(seed, bad),
        "build_diagram robot": lambda bad: build_diagram(bad, plan),
        "build_diagram trajectory": lambda bad: build_diagram(seed, bad),
        "build_diagram config": lambda bad: build_diagram(seed, plan, bad or "pid"),
        "run": lambda bad: run(bad),
        "calibrate_self": lambda bad: calibrate_self(bad, np.full((30, 8), 0.3)),
    }


@pytest.mark.parametrize("bad", [None, "seed"], ids=["None", "a name"])
def test_a_wrong_argument_type_in_the_public_api_is_one_typed_error_naming_it(bad):
    """It was a bare AttributeError or TypeError from deep inside (issue 43)."""
    from cdpr_drake.common.errors import ArgumentError

    for name, call in _library_calls().items():
        with pytest.raises(ArgumentError, match="expected a") as caught:
            call(bad)
        assert isinstance(caught.value, CdprError) and isinstance(caught.value, TypeError), name


def test_a_complex_pose_is_refused_not_cast():
    from cdpr_drake import inverse_kinematics

    seed = CableRobot.preset("seed")
    for pose in (seed.home_pose + 1e-3j, [0.0, 0.0, 0.15, 0.0, 0.0, 1j]):
        with pytest.raises(CdprError, match="complex"):
            inverse_kinematics(seed, pose)


def test_a_plan_is_checked_at_least_at_100_hz_whatever_rate_its_csv_has(tmp_path):
    """At --rate 1e-9 the check saw 2 samples and said OK (issue 43); now it checks at 100 Hz."""
    import json

    from cdpr_drake.jobs.trajectory import trajectory_job
    from cdpr_drake.planning.trajectories import default_trajectory

    seed = CableRobot.preset("seed")
    out = tmp_path / "t"
    report = trajectory_job(seed, default_trajectory(seed, duration=1.0, hold=0.1), "task", str(out), rate_hz=1e-9)
    assert report.times.size == 121  # 1.2 s at 100 Hz
    summary = json.loads((out / "trajectory_check.json").read_text())
    assert summary["rate_hz"] == 1e-9 and summary["checked_at_hz"] == 100.0
    assert len((out / "cable_trajectory.csv").read_text().splitlines()) == 1 + 2  # the header, then 2 rows


def test_the_workspace_says_what_its_model_leaves_out():
    from cdpr_drake.jobs.workspace import model_notes

    seed = CableRobot.preset("seed")  # 0.4 N m on 10 mm spools: 40 N, below f_max 60 N
    assert any("pull at most 40 N" in note for note in model_notes(seed))
    heavy = seed.replace(cable_weight=np.full(seed.n_cables, 1e4), torque_max=np.full(seed.n_cables, 10.0))
    notes = model_notes(heavy)
    assert len(notes) == 1 and "their weight (10000 N/m) is not taken" in notes[0]


def test_an_option_given_a_double_dash_is_one_error_and_minus_zero_is_zero(capsys, tmp_path):
    """argparse gave "--resolution=--" as an empty list, past the type check (an internal error), and -0
    reached numpy's random draws as a scale of -0.0 ("scale < 0")."""
    from cdpr_drake.common.input_checks import parse_number

    assert main(["workspace", "--resolution=--", "--out", str(tmp_path / "w")]) == 2
    assert "--resolution: expected a value, got '--'" in capsys.readouterr().err
    assert str(parse_number("-0")) == "0.0" and str(parse_number("-0.0e0")) == "0.0"


def test_a_scenario_fault_names_its_cable_by_index_as_fault_does(tmp_path):
    """``cable: 0`` got Drake's type message, although --fault takes indices (issue 43)."""
    from cdpr_drake.settings.scenario import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text("faults: [{kind: cable_break, cable: 0, time: 1.0}, {kind: cable_break, cable: top_pp, time: 2}]\n")
    faults = load_scenario(str(path)).faults
    assert [f.spec() for f in faults] == ["cable_break:0:1.0", "cable_break:top_pp:2.0"]
    path.write_text("faults: [{kind: cable_break, cable: 0.5, time: 1.0}]\n")
    with pytest.raises(ConfigError, match=r"field 'cable': expected a name \(a string\) or a whole number, got 0.5"):
        load_scenario(str(path))


def test_a_build_expected_past_an_hour_is_refused_before_it_simulates(tmp_path, capsys, monkeypatch):
    from cdpr_drake import cli
    from cdpr_drake.jobs import build as build_job

    monkeypatch.setattr(build_job, "expected_wall_seconds", lambda ticks, n: 7200.0)  # hours of plan, without the hours
    assert cli.main(["build", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "this run would take about 2 h" in err and "--long" in err
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("settings:\n#  kp: 100\n", None),  # every line under it commented out: the defaults
        ("settings: null\n", None),
        ("settings: []\n", "settings: expected a mapping, got []"),
        ("settings: false\n", "settings: expected a mapping, got False"),
        ("faults: [{kind: cable_break, cable: '3', time: 1.5}]\n", "'3' is quoted; write 3 for the cable's index"),
    ],
)
def test_an_empty_or_odd_scenario_section_is_the_defaults_or_one_error(tmp_path, text, message):
    """An empty settings: reached Drake's loader as null and its AssertionError (an internal error)."""
    from cdpr_drake.settings.scenario import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text(text)
    if message is None:
        assert load_scenario(str(path)).config() == default_settings("seed")
    else:
        with pytest.raises(ConfigError, match=re.escape(message)):
            load_scenario(str(path))


def test_a_named_robot_wins_over_the_waypoint_files_and_the_files_over_the_seed(tmp_path):
    """--robot seed was also the CLI's "not given": with a waypoint file naming another robot, the seed that
    was asked for was replaced by the file's."""
    from cdpr_drake.jobs.simulate import plan_motion

    path = tmp_path / "tour.yaml"
    path.write_text("robot: seed_crossed\nspace: task\nwaypoints:\n  - {xyz: [0, 0, 0.15], time: 0}\n"
                    "  - {xyz: [0.02, 0, 0.15], duration: 1.0}\n")  # fmt: skip
    assert plan_motion("seed", str(path))[0].name == "seed"
    assert plan_motion(None, str(path))[0].name == "seed_crossed"
    assert plan_motion(None, None)[0].name == "seed"


def test_simulate_says_where_its_default_move_goes_and_why(capsys, tmp_path):
    from cdpr_drake import cli
    from cdpr_drake.jobs.simulate import default_move_note
    from cdpr_drake.planning.trajectories import default_trajectory, workspace_move

    seed = CableRobot.preset("seed")
    assert "the paper's P0 to P1" in default_move_note(seed, default_trajectory(seed))
    cogiro = CableRobot.preset("cogiro")
    assert "from its home pose" in default_move_note(cogiro, default_trajectory(cogiro))
    moved = workspace_move(cogiro, start=cogiro.home_pose + np.r_[0.5, 0, 0, 0, 0, 0])
    assert "from the held pose nearest its home pose" in default_move_note(cogiro, moved)
    assert cli.main(["simulate", "--out", str(tmp_path / "s")]) == 0
    assert "the default move: xyz [-0.1, -0.06, 0.12] -> [0.1, 0.06, 0.18] m" in capsys.readouterr().out
