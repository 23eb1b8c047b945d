"""The settings grouped by concern, resolved once per run into a type that cannot say "auto", and the earlier
release's flat keys still read (with a warning) in files, sweeps, scenarios and Python."""

from __future__ import annotations

import dataclasses
import warnings

import pytest

from cdpr_drake.common.errors import ConfigError, SettingsRenamedWarning
from cdpr_drake.diagrams import build_diagram
from cdpr_drake.diagrams import loop as loop_module
from cdpr_drake.diagrams import station as station_module
from cdpr_drake.diagrams.controllers import make_pid_controller
from cdpr_drake.diagrams.station import make_station
from cdpr_drake.experiments.spec import spec_from_dict
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.trajectories import default_trajectory
from cdpr_drake.settings import resolution
from cdpr_drake.settings.scenario import load_scenario
from cdpr_drake.settings.simulation import (
    FLAT_KEYS,
    GROUPS,
    ComputedTorqueSettings,
    Encoders,
    PlantRealism,
    ResolvedConfig,
    SimulationConfig,
    load_config,
    setting_paths,
    with_settings,
)

SEED = CableRobot.load("seed")
FLAT_FILE = (
    "ea_error: 0.2\ncoulomb_friction: false\nencoder_counts: 8192\nkp: 0.5\nct_damping: 0.8\nlog_period: 0.004\n"
)
NESTED_FILE = (
    "plant: {ea_error: 0.2, coulomb_friction: false}\nencoders: {counts: 8192}\npid: {kp: 0.5}\n"
    "computed_torque: {damping: 0.8}\nlogging: {log_period: 0.004}\n"
)


def test_every_flat_key_names_a_setting_of_its_group_and_the_groups_are_the_issues_concerns():
    assert set(GROUPS) == {"plant", "encoders", "pid", "computed_torque", "logging"}
    paths = setting_paths()
    assert all(path in paths for path in FLAT_KEYS.values())
    assert not set(FLAT_KEYS) & set(paths)  # an old name is no new one


def test_an_old_flat_settings_file_loads_to_the_nested_one_with_one_warning_per_key(tmp_path):
    old, new = tmp_path / "old.yaml", tmp_path / "new.yaml"
    old.write_text(FLAT_FILE)
    new.write_text(NESTED_FILE)
    with pytest.warns(SettingsRenamedWarning) as caught:
        flat = load_config(str(old))
    messages = [str(w.message) for w in caught]
    assert len(messages) == 6 and any("'encoder_counts' is now 'encoders.counts'" in m for m in messages)
    assert all(str(old) in m for m in messages)
    assert flat == load_config(str(new))
    assert flat.plant == PlantRealism(ea_error=0.2, coulomb_friction=False) and flat.encoders.counts == 8192
    assert flat.pid.kp == 0.5 and flat.pid.ki == "auto" and flat.computed_torque.damping == 0.8


def test_a_dotted_path_is_a_key_too_and_one_setting_given_twice_is_refused(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("plant.ea_error: 0.3\nplant: {coulomb_friction: false}\n")
    assert load_config(str(path)).plant == PlantRealism(ea_error=0.3, coulomb_friction=False)
    path.write_text("plant.ea_error: 0.3\nplant: {ea_error: 0.1}\n")
    with pytest.raises(ConfigError, match="'plant.ea_error': given twice"):
        load_config(str(path))
    path.write_text("plant: {ea_eror: 0.1}\n")
    with pytest.raises(ConfigError, match="field 'plant': field 'ea_eror': unknown field .*did you mean 'ea_error'"):
        load_config(str(path))
    path.write_text("plant: {ea_error: 20.0}\n")
    with pytest.raises(ConfigError, match="field 'plant.ea_error': 20 is out of range"):
        load_config(str(path))


def test_python_takes_groups_as_dataclasses_or_mappings_and_the_old_keywords_with_a_warning():
    assert SimulationConfig(plant={"ea_error": 0.2}).plant == PlantRealism(ea_error=0.2)
    base = SimulationConfig(encoders=Encoders(noise=1e-4))
    changed = base.replace(encoders={"counts": 0})
    assert changed.encoders == Encoders(counts=0, noise=1e-4)  # a mapping changes only its fields
    assert with_settings(base, {"encoders.counts": 0}) == changed
    with pytest.warns(SettingsRenamedWarning, match="'ea_error' is now 'plant.ea_error'"):
        old = SimulationConfig(ea_error=0.2)
    assert old == SimulationConfig(plant={"ea_error": 0.2})
    with pytest.warns(SettingsRenamedWarning, match="'kp' is now 'pid.kp'"):
        assert base.replace(kp=0.4).pid.kp == 0.4
    with pytest.warns(SettingsRenamedWarning, match="'encoder_noise' is now 'encoders.noise'"):
        assert base.encoder_noise == 1e-4
    with pytest.raises(ConfigError, match="field 'plant': field 'ea_eror': unknown field"):
        with_settings(base, {"plant.ea_eror": 0.1})
    with pytest.raises(AttributeError):
        base.no_such_setting  # noqa: B018


def test_an_old_sweep_axis_runs_as_its_new_path():
    with pytest.warns(SettingsRenamedWarning, match="'ea_error' is now 'plant.ea_error'"):
        spec = spec_from_dict({"job": "simulate", "runs": 2, "vary": {"ea_error": {"uniform": [0.0, 0.1]}}})
    params = spec.run(1).params
    assert "plant.ea_error" in params and "ea_error" not in params and 0.0 <= params["plant.ea_error"] <= 0.1


def test_an_old_scenario_settings_key_is_read_at_its_new_place(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text("robot: seed\nsettings: {encoder_noise: 1.0e-4, plant: {coulomb_friction: false}}\n")
    with pytest.warns(SettingsRenamedWarning, match="'encoder_noise' is now 'encoders.noise'"):
        scenario = load_scenario(str(path))
    config = scenario.config()
    assert config.encoders.noise == 1.0e-4 and config.plant.coulomb_friction is False
    assert config.plant.ea_error == 0.1  # the rest of the group: the robot's shipped settings (the defaults)


def test_a_resolved_config_cannot_say_auto():
    with pytest.raises(ConfigError, match='a resolved config cannot say "auto"'):
        ResolvedConfig()
    fields = {f.name: getattr(SimulationConfig(), f.name) for f in dataclasses.fields(SimulationConfig)}
    numbers = {
        **fields,
        "control_period": 1e-3,
        "time_step": 1e-3,
        "tracking_tolerance": 1e-3,
        "tension_margin": 1.0,
        "encoders": Encoders(counts=4096),
        "pid": {"kp": 1.0, "ki": 1.0, "kd": 0.01},
        "computed_torque": None,
    }
    resolved = ResolvedConfig(**numbers)
    with pytest.raises(ConfigError, match="'auto'|\"auto\""):
        resolved.replace(time_step="auto")
    with pytest.raises(ConfigError, match="needs its settings computed_torque"):
        resolved.replace(controller="computed_torque")
    assert resolved.replace(computed_torque=ComputedTorqueSettings(frequency_hz=5.0), controller="computed_torque")


def count_resolutions(monkeypatch) -> list:
    """The (config, poses) of every resolve_loop call, wherever it was imported."""
    calls = []
    real = resolution.resolve_loop

    def counted(robot, config, poses):
        calls.append((config, poses))
        return real(robot, config, poses)

    for module in (resolution, loop_module, station_module):
        monkeypatch.setattr(module, "resolve_loop", counted)
    return calls


def test_a_run_resolves_its_settings_once_and_everything_sees_that_one_object(monkeypatch):
    calls = count_resolutions(monkeypatch)
    seen = []

    def factory(robot, config):
        seen.append(config)
        return make_pid_controller(robot, config)

    loop = build_diagram(SEED, default_trajectory(SEED, duration=0.2), controller=factory)
    assert len(calls) == 1 and not isinstance(calls[0][0], ResolvedConfig)
    assert isinstance(loop.config, ResolvedConfig) and seen == [loop.config]
    assert loop.config.computed_torque is None  # a PID run holds no computed-torque settings it did not resolve
    assert "auto" not in (loop.config.time_step, loop.config.encoders.counts, loop.config.pid.kp)


def test_a_bare_station_resolves_at_its_start_pose(monkeypatch):
    calls = count_resolutions(monkeypatch)
    make_station(SEED, SimulationConfig())
    assert len(calls) == 1 and calls[0][1].shape == (1, 6)


def test_an_old_and_a_new_sweep_name_of_one_setting_are_refused():
    with pytest.raises(Exception, match="'kp' and 'pid.kp' are one setting, given twice"):
        with pytest.warns(SettingsRenamedWarning):
            spec_from_dict({"job": "simulate", "fixed": {"kp": 0.5, "pid.kp": 0.4}})


def test_build_diagram_takes_a_robot_a_plan_settings_and_options_and_its_old_keywords_with_a_warning():
    import inspect

    from cdpr_drake.diagrams import LoopOptions
    from cdpr_drake.settings.fault_schedule import Fault, FaultSchedule

    named = [p for p in inspect.signature(build_diagram).parameters.values() if p.kind != p.VAR_KEYWORD]
    assert [p.name for p in named] == ["robot", "trajectory", "config", "options", "space", "controller", "t_final"]
    move = default_trajectory(SEED, duration=0.2)
    faults = FaultSchedule((Fault("cable_break", 1, 0.1),))
    with pytest.warns(DeprecationWarning, match=r"build_diagram\(faults=...\) is now .*LoopOptions\(faults="):
        old = build_diagram(SEED, move, faults=faults)
    new = build_diagram(SEED, move, options=LoopOptions(faults=faults))
    assert old.faults is faults and new.faults is faults
    assert [s.get_name() for s in old.diagram.GetSystems()] == [s.get_name() for s in new.diagram.GetSystems()]
    assert "supervisor" in [s.get_name() for s in new.diagram.GetSystems()]
    with pytest.raises(TypeError, match="unexpected keyword argument 'meshcats'"):
        build_diagram(SEED, move, meshcats=None)
    with pytest.raises(Exception, match="options"):
        build_diagram(SEED, move, None, {"faults": faults})


@pytest.mark.parametrize(
    "text",
    [
        "plant: {coulomb_friction: false}\nea_error: 0.2\n",  # a group, then an old flat key of it
        "ea_error: 0.2\nplant: {coulomb_friction: false}\n",
        "plant: {ea_error: 0.2}\nplant.coulomb_friction: false\n",  # a group, then a dotted path into it
        "plant.coulomb_friction: false\nplant: {ea_error: 0.2}\n",
    ],
)
def test_a_group_and_a_path_into_it_merge_in_either_order(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SettingsRenamedWarning)
        assert load_config(str(path)).plant == PlantRealism(ea_error=0.2, coulomb_friction=False)
    given = {"ea_error": 0.3}
    config = SimulationConfig(plant=given, **{"plant.coulomb_friction": False})
    assert config.plant == PlantRealism(ea_error=0.3, coulomb_friction=False) and given == {"ea_error": 0.3}
    base = SimulationConfig(plant=PlantRealism(ea_error=0.4), **{"plant.coulomb_friction": False})
    assert base.plant == PlantRealism(ea_error=0.4, coulomb_friction=False)
    with pytest.raises(ConfigError, match=r"setting 'plnt.ea_error': unknown \(did you mean 'plant.ea_error'\?\)"):
        SimulationConfig(**{"plnt.ea_error": 1.0})


def test_a_settings_file_is_laid_over_the_robots_shipped_settings(tmp_path):
    from cdpr_drake.jobs.simulate import load_settings

    path = tmp_path / "s.yaml"
    path.write_text("plant: {coulomb_friction: false}\nencoders: {noise: 1.0e-4}\n")
    building = load_settings(str(path), "building")
    assert building.plant.cable_model == "catenary" and not building.plant.coulomb_friction  # merged by group
    assert building.encoders.counts == 16384 and building.encoders.noise == 1e-4
    assert building.control_period == 0.002 and building.pid.kp == 1000.0
    assert load_settings(str(path), "seed").control_period == 1e-3  # the seed's shipped rate stays
    assert load_settings(str(path), "some_robot_file_name").control_period == "auto"
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("robot: building\nsettings: {plant: {coulomb_friction: false}}\n")
    config = load_scenario(str(scenario)).config()
    assert config.plant.cable_model == "catenary" and config.plant.coulomb_friction is False


def test_a_resolved_config_without_a_group_says_so_and_takes_one_back():
    loop = build_diagram(SEED, default_trajectory(SEED, duration=0.2))
    with pytest.raises(ConfigError, match="this run's pid controller resolved no computed_torque settings"):
        loop.config.get("computed_torque.damping")
    ct = loop.config.replace(controller="computed_torque", computed_torque={"frequency_hz": 5.0})
    assert ct.computed_torque == ComputedTorqueSettings(frequency_hz=5.0)


def test_a_sweep_may_fix_a_setting_to_auto():
    from cdpr_drake.settings.simulation import default_settings

    spec = spec_from_dict({"job": "simulate", "robot": "seed", "fixed": {"control_period": "auto"}})
    params = spec.run(0).params
    assert params == {"control_period": "auto"}
    assert with_settings(default_settings(SEED), params).control_period == "auto"  # as the sweep lays it
    with pytest.raises(Exception, match="expected a number"):
        spec_from_dict({"job": "simulate", "fixed": {"feedforward_rate_hz": "auto"}})
