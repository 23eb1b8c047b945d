"""The cable controllers as typed variants: one registry, every list of names from it, a user's controller
through every entry point with no edit of the package, and an unknown name refused with the choices."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.systems.framework import LeafSystem

from cdpr_drake.cli import CONTROLLER_HELP, main
from cdpr_drake.common.errors import ConfigError, ExperimentError
from cdpr_drake.diagrams import CdprLoop, build_diagram
from cdpr_drake.diagrams.controllers import make_cable_controller, make_pid_controller
from cdpr_drake.experiments.runner import run_sweep
from cdpr_drake.experiments.spec import spec_from_dict
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.settings.controllers import COMPUTED_TORQUE, PID, controller_names, controller_variant
from cdpr_drake.settings.simulation import SimulationConfig, load_config

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
PLUGIN = "controller_plugin:SPOOL_PD"  # tests/controller_plugin.py, on the path as a user's module is
SEED = CableRobot.preset("seed")


@pytest.fixture
def plugin_path(monkeypatch):
    """tests/ on this process's path and on its subprocesses' (PYTHONPATH), as a user's package would be."""
    monkeypatch.syspath_prepend(str(TESTS))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))


def _docs_table_names() -> list[str]:
    """The controller names in docs/simulation.md's table under "## Controllers"."""
    section = (ROOT / "docs" / "simulation.md").read_text().split("\n## Controllers\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\| `([a-z_]+)` \|", section, flags=re.M)


def test_every_list_of_controller_names_is_the_registry():
    builtin = ("pid", "computed_torque")
    assert controller_names()[:2] == builtin
    assert controller_variant("pid") is PID and controller_variant("computed_torque") is COMPUTED_TORQUE
    assert _docs_table_names() == list(builtin)
    for name in builtin:
        assert name in CONTROLLER_HELP
    with pytest.raises(ConfigError) as e:
        SimulationConfig(controller="lqr")
    assert f"is none of {', '.join(controller_names())}" in str(e.value)


@pytest.mark.parametrize(
    "name, message",
    [
        ("lqr", "is none of pid, computed_torque"),
        ("PID", "is none of pid, computed_torque"),
        (7, "7 is none of"),
        ("no_such_module:X", "no module 'no_such_module' on the Python path"),
        ("cdpr_drake.settings.controllers:AUTO", "a str, not a ControllerVariant"),
        ("cdpr_drake.settings.controllers:NOTHING", "has no 'NOTHING'"),
    ],
)
def test_an_unknown_controller_is_one_error_naming_the_choices(name, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        SimulationConfig(controller=name)


def test_an_unknown_controller_or_cable_law_is_refused_at_every_entry_point(tmp_path, capsys):
    settings = tmp_path / "settings.yaml"
    settings.write_text("controller: lqr\n")
    with pytest.raises(ConfigError, match="'lqr' is none of pid, computed_torque"):
        load_config(str(settings))
    for command in (["simulate", "--controller", "lqr"], ["tune", "--controller", "lqr"]):
        assert main([*command, "--out", str(tmp_path / command[0])]) == 2
        assert "'lqr' is none of pid, computed_torque" in capsys.readouterr().err
    for field, choices in (("controller", "pid, computed_torque"), ("plant.cable_model", "straight, catenary")):
        spec = {"name": "s", "job": "simulate", "robot": "seed", "runs": 1, "fixed": {field: "rope"}}
        with pytest.raises(ExperimentError, match=f"fixed: '{field}': .*{choices}"):
            spec_from_dict(spec)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("robot: seed\nsettings: {plant: {cable_model: rope}}\n")
    assert main(["simulate", "--scenario", str(scenario), "--out", str(tmp_path / "sc")]) == 2
    assert "expected one of straight, catenary, got 'rope'" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="is none of pid"):
        build_diagram(SEED, default_trajectory(SEED, duration=0.2), SimulationConfig().replace(controller="x y"))


@pytest.mark.subprocess
def test_a_users_controller_runs_through_simulate_tune_and_a_sweep_with_no_edit_of_the_package(tmp_path, plugin_path):
    # simulate, in a new process: the name alone brings the user's module in
    out = tmp_path / "simulate"
    done = subprocess.run(
        [sys.executable, "-m", "cdpr_drake", "simulate", "--controller", PLUGIN, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    met = "met" if metrics["loop"]["targets_met"] else "NOT met (metrics.json: loop.targets_met false)"
    assert f"loop ({PLUGIN} at 1000 Hz): gain margin {metrics['loop']['gain_margin']:.2f}" in done.stdout
    assert f"damping and margin targets {met}" in done.stdout
    assert metrics["controller"] == PLUGIN
    assert set(metrics["gains"]) == {"pid"} and set(metrics["gains"]["pid"]) == {"kp", "kd"}
    assert len(metrics["gains"]["pid"]["kp"]) == SEED.n_cables
    assert metrics["loop"]["gain_margin"] >= 2.0
    assert metrics["rms_position_error_m"] < 1e-3 and metrics["slack_events"] == 0
    # tune, here: the design is the plugin's, the file names the plugin, and simulate --config reads it back
    settings = tmp_path / "settings.yaml"
    assert main(["tune", "--controller", PLUGIN, "--out", str(settings)]) == 0
    written = yaml.safe_load(settings.read_text())
    assert written["controller"] == PLUGIN and set(written) == {"controller", "control_period", "time_step", "pid"}
    assert set(written["pid"]) == {"kp", "kd"}
    loaded = load_config(str(settings))
    assert loaded.controller == PLUGIN and np.allclose(loaded.pid.kp, metrics["gains"]["pid"]["kp"])
    # a sweep over the plugin's gain
    spec = spec_from_dict(
        {
            "name": "plugin",
            "job": "simulate",
            "robot": "seed",
            "runs": 1,
            "vary": {"pid.kp": [0.6 * metrics["gains"]["pid"]["kp"][0], metrics["gains"]["pid"]["kp"][0]]},
            "fixed": {"controller": PLUGIN, "estimator_period": 0.05},
            "metrics": ["rms_position_error_m", "slack_events"],
        }
    )
    outcome = run_sweep(spec, str(tmp_path / "sweep"), workers=1)
    assert outcome.complete and outcome.errors == 0
    rms = outcome.table.column("rms_position_error_m").to_pylist()
    assert all(0 < r < 1e-3 for r in rms) and rms[0] != rms[1]


def test_a_users_controller_factory_is_given_the_settings_the_run_resolved():
    seen = []

    def factory(robot, config):
        seen.append(config)
        return make_pid_controller(robot, config)

    station = build_diagram(SEED, default_trajectory(SEED, duration=0.2), controller=factory)
    assert seen == [station.config] and station.controller_kind == "custom"
    assert "auto" not in (seen[0].time_step, seen[0].encoders.counts, seen[0].tension_margin, seen[0].pid.kp)
    with pytest.raises(ConfigError, match="the factory returned int, not a Drake System"):
        build_diagram(SEED, default_trajectory(SEED, duration=0.2), controller=lambda robot, config: 3)


BAD_VARIANTS = """
import numpy as np
from pydrake.systems.framework import LeafSystem
from cdpr_drake.diagrams.controllers import make_cable_controller, make_pid_controller
from cdpr_drake.settings.controllers import PID, ControllerDesign, ControllerVariant, design_pid_loop


def good(robot, config, poses, tensions):
    return design_pid_loop(robot, config, poses, tensions)


def raises(robot, config, poses, tensions):
    return 1 / 0


def left_auto(robot, config, poses, tensions):
    d = good(robot, config, poses, tensions)
    return ControllerDesign(d.config.replace(pid={"kp": "auto"}), d.gains, d.reports, d.design)


def string_gains(robot, config, poses, tensions):
    d = good(robot, config, poses, tensions)
    return ControllerDesign(d.config, "gains", d.reports, d.design)


def no_reports(robot, config, poses, tensions):
    d = good(robot, config, poses, tensions)
    return ControllerDesign(d.config, d.gains, (), d.design)


def build_fails(robot, config, space, corrected, theta0):
    raise ValueError("builder exploded")


class Nine(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("spool_torque", 9, lambda context, output: output.SetFromVector(np.zeros(9)))


def nine(robot, config, space, corrected, theta0):
    return Nine()


def variant(design=good, builder=make_pid_controller, fields=("pid.kp", "pid.ki", "pid.kd")):
    return ControllerVariant(name="bad", summary="", fields=fields, design=design, builder=builder)


DESIGN_RAISES = variant(design=raises)
DESIGN_NONE = variant(design=lambda *a: None)
DESIGN_AUTO = variant(design=left_auto)
DESIGN_GAINS = variant(design=string_gains)
DESIGN_EMPTY = variant(design=no_reports)
FIELDS = variant(fields=("pid.kp", "no_such_field"))
BUILDER_RAISES = variant(builder=build_fails)
BUILDER_NONE = variant(builder=lambda *a: None)
BUILDER_NINE = variant(builder=nine)
"""


@pytest.fixture
def bad_variants(tmp_path, monkeypatch):
    (tmp_path / "bad_variants.py").write_text(BAD_VARIANTS)
    monkeypatch.syspath_prepend(str(tmp_path))


@pytest.mark.parametrize(
    "name, message",
    [
        ("DESIGN_RAISES", "its design failed: ZeroDivisionError: division by zero"),
        ("DESIGN_NONE", "its design returned NoneType, not a ControllerDesign"),
        ("DESIGN_AUTO", 'its design left pid.kp unresolved ("auto")'),
        ("DESIGN_GAINS", "its design's gains are str, not LoopGains"),
        ("DESIGN_EMPTY", "its design gave no LoopReport"),
        ("FIELDS", "its fields name no setting: no_such_field"),
        ("BUILDER_RAISES", "its builder failed: ValueError: builder exploded"),
        ("BUILDER_NONE", "its builder returned NoneType, not a System"),
        ("BUILDER_NINE", "its output 'spool_torque' has size 9, for 8 cables"),
    ],
)
def test_a_users_broken_controller_is_one_error_naming_it_not_an_internal_error(
    bad_variants, name, message, capsys, tmp_path
):
    spec = f"bad_variants:{name}"
    with pytest.raises(ConfigError, match=re.escape(f"controller '{spec}': {message}")):
        build_diagram(SEED, default_trajectory(SEED, duration=0.2), SimulationConfig(controller=spec))
    assert main(["tune", "--controller", spec, "--out", str(tmp_path / "settings.yaml")]) == 2
    err = capsys.readouterr().err
    assert message in err and "internal error" not in err and not (tmp_path / "settings.yaml").exists()


def test_refusals_and_misuses_say_what_to_do(bad_variants):
    move = default_trajectory(SEED, duration=0.2)
    with pytest.raises(ConfigError, match="design them with: cdpr-drake tune --robot seed --controller pid"):
        build_diagram(
            SEED, move, SimulationConfig(control_period=1e-3, pid={"kp": 50.0})
        )  # a gain of the user's that the loop cannot take
    with pytest.raises(ConfigError, match="is named in the settings"):
        build_diagram(SEED, move, controller=PID)
    with pytest.raises(ConfigError, match="controller OldNames: called as factory.*, it failed: TypeError"):
        build_diagram(SEED, move, controller=OldNames)  # a class that takes no (robot, config)
    station = build_diagram(SEED, move)
    with pytest.raises(ConfigError, match="a System goes in one Diagram only"):
        build_diagram(SEED, move, controller=station.controller)
    with pytest.raises(ConfigError, match="follows a task-space plan, not a cable-space one"):
        make_cable_controller(
            SEED, build_diagram(SEED, move, SimulationConfig(controller="computed_torque")).config, "cable"
        )


class OldNames(LeafSystem):
    """A user's controller of an earlier release: its plan input had another name."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.DeclareVectorInputPort("pose_trajectory", 12)
        self.DeclareVectorOutputPort("spool_torque", n, lambda context, output: output.SetFromVector(np.zeros(n)))


class FactoryClass(OldNames):
    """A System class taking (robot, config): a factory as a scenario's controller: names one."""

    def __init__(self, robot, config) -> None:
        LeafSystem.__init__(self)
        n = robot.n_cables
        self.DeclareVectorInputPort("measured_spool_state", 2 * n)
        self.DeclareVectorOutputPort("spool_torque", n, lambda context, output: output.SetFromVector(np.zeros(n)))


def test_old_signal_names_the_deprecated_loop_name_and_factories_say_what_changed():
    move = default_trajectory(SEED, duration=0.2)
    with pytest.raises(ConfigError, match="input 'pose_trajectory' is now named 'desired_pose'"):
        build_diagram(SEED, move, controller=OldNames(SEED.n_cables))
    with pytest.deprecated_call(match="CdprStation is now CdprLoop") as caught:
        from cdpr_drake.diagrams import CdprStation
    assert CdprStation is CdprLoop and caught.list[0].filename == __file__  # the warning points at the user's line
    assert build_diagram(SEED, move, controller=FactoryClass).controller_kind == "custom"  # a class is a factory

    def broken(robot, config):
        raise ValueError("my factory is broken")

    with pytest.raises(ConfigError, match="called as factory\\(robot, config\\), it failed: ValueError: my factory"):
        build_diagram(SEED, move, controller=broken)


def test_a_refusal_names_only_the_settings_the_user_gave():
    move = default_trajectory(SEED, duration=0.2)
    with pytest.raises(ConfigError) as e:
        build_diagram(
            SEED, move, SimulationConfig(controller="computed_torque", computed_torque={"frequency_hz": 100.0})
        )
    assert "--controller computed_torque" in str(e.value) and "the given computed_torque.frequency_hz are" in str(
        e.value
    )


def test_a_refusals_hint_names_a_robot_the_command_can_open():
    from cdpr_drake.settings.resolution import robot_argument

    assert robot_argument(SEED) == "seed"
    assert robot_argument(SEED.replace(name="hall8")) == "<its robot file>"  # a file's name: is no file
