"""YAML values PyYAML cannot build, and files that are not regular files: one error naming the file (issue 26)."""

from __future__ import annotations

import ast
import math
import os
import re
import tempfile

import pytest

from cdpr_drake import CableRobot
from cdpr_drake.common.errors import CdprError, ConfigError
from cdpr_drake.common.input_checks import parse_yaml
from cdpr_drake.construction import load_plan
from cdpr_drake.experiments.spec import load_spec
from cdpr_drake.planning.waypoints import load_waypoints
from cdpr_drake.settings.scenario import load_scenario
from cdpr_drake.settings.simulation import load_config
from cdpr_drake.testing.fuzz import yaml_readings

LOADERS = {
    "robot": CableRobot.load,
    "settings": load_config,
    "waypoints": load_waypoints,
    "plan": load_plan,
    "sweep": load_spec,
    "scenario": load_scenario,
}
BAD_VALUES = [
    ("x: !!timestamp x\n", "is not a valid timestamp"),
    ("x: !!int abc\n", "is not a valid int"),
    ("x: !!int ''\n", "is not a valid int"),
    ("x: !!int 0x10\n", "is not a valid int"),
    ("x: !!bool yes\n", "is not a valid bool"),
    ("x: !!float .\n", "is not a valid float"),
    ("x: !!bool maybe\n", "is not a valid bool"),
    ("x: " + "9" * 5000 + "\n", "is not a valid int"),
]


@pytest.mark.parametrize("kind", sorted(LOADERS))
@pytest.mark.parametrize(("text", "message"), BAD_VALUES, ids=[t[:14] for t, _ in BAD_VALUES])
def test_a_value_yaml_cannot_build_is_one_error_naming_the_file_and_line(tmp_path, kind, text, message):
    path = tmp_path / f"{kind}.yaml"
    path.write_text(text)
    with pytest.raises(CdprError) as caught:
        LOADERS[kind](str(path))
    assert str(caught.value).startswith(str(path)) and "line 1" in str(caught.value)
    assert message in str(caught.value)


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_fifo_is_refused_at_once_not_read(tmp_path, kind):
    path = tmp_path / "pipe.yaml"
    os.mkfifo(path)  # opening it for reading would block until a writer came
    with pytest.raises(CdprError, match="is a FIFO, not a regular file"):
        LOADERS[kind](str(path))


# ------------------------------------------------- the table of readings (issue 43)
READINGS = yaml_readings()


def _expected(reading: str):
    return {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}.get(reading) or ast.literal_eval(reading)


def test_the_table_of_readings_is_there_and_covers_the_issues_forms():
    forms = {text for text, _ in READINGS}
    assert len(READINGS) >= 30
    assert {"010", "1:30", "0x10", "1_0", "1e-3", "2e0", "'false'", "yes", "2024-01-01"} <= forms


@pytest.mark.parametrize(("text", "reading"), READINGS, ids=[t for t, _ in READINGS])
def test_every_loader_reads_a_value_as_the_table_says(text, reading):
    if reading == "refused":
        with pytest.raises(ConfigError, match="line 1: .* is not a valid"):
            parse_yaml(f"x: {text}\n", "t.yaml", ConfigError)
        return
    value = parse_yaml(f"x: {text}\n", "t.yaml", ConfigError)["x"]
    want = _expected(reading)
    assert type(value) is type(want)
    assert value == want or (isinstance(want, float) and math.isnan(want) and math.isnan(value))


NUMBER_ROWS = [(t, r) for t, r in READINGS if r != "refused" and isinstance(_expected(r), int | float)]


@pytest.mark.parametrize(("text", "reading"), NUMBER_ROWS, ids=[t for t, _ in NUMBER_ROWS])
def test_a_settings_file_reads_a_number_as_the_table_says_through_both_parses(tmp_path, text, reading):
    want = _expected(reading)
    path = tmp_path / "settings.yaml"
    path.write_text(f"tension_margin: {text}\n", encoding="utf-8")
    if isinstance(want, bool) or not math.isfinite(want) or not 0 <= want <= 1e3:
        with pytest.raises(ConfigError, match="tension_margin"):
            load_config(str(path))
        return
    assert load_config(str(path)).tension_margin == want
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(f"settings: {{tension_margin: {text}}}\nt_final: {text}\n", encoding="utf-8")
    if want > 0:
        loaded = load_scenario(str(scenario))
        assert loaded.config().tension_margin == want and loaded.t_final == want


STRING_ROWS = [(t, r) for t, r in READINGS if r != "refused" and isinstance(_expected(r), str)]


@pytest.mark.parametrize(("text", "reading"), STRING_ROWS, ids=[t for t, _ in STRING_ROWS])
def test_a_form_read_as_a_string_is_refused_where_a_number_belongs(tmp_path, text, reading):
    robot = tmp_path / "robot.yaml"
    base = CableRobot.load("seed").to_yaml()
    robot.write_text(re.sub(r"(?m)^mass: .*$", f"mass: {text}", base), encoding="utf-8")
    with pytest.raises(CdprError, match="mass"):
        CableRobot.load(str(robot))
    settings = tmp_path / "settings.yaml"
    settings.write_text(f"plant:\n  ea_error: {text}\nfeedforward: {text}\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="ea_error"):
        load_config(str(settings))
    waypoints = tmp_path / "waypoints.yaml"
    waypoints.write_text(f"waypoints:\n  - {{xyz: [0, 0, 0.15], time: 0}}\n  - xyz: [0, 0, 0.2]\n    time: {text}\n")
    with pytest.raises(CdprError, match="time"):
        load_waypoints(str(waypoints))


def test_a_robot_file_reads_a_leading_zero_as_decimal():
    text = re.sub(r"(?m)^mass: .*$", "mass: 010", CableRobot.load("seed").to_yaml())
    assert "mass: 010" in text
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "robot.yaml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        assert CableRobot.load(path).mass == 10.0


@pytest.mark.parametrize("text", ["'false'", '"true"', "'1'", "yes", "on"])
def test_a_quoted_or_yaml_1_1_boolean_is_no_boolean_in_a_scenario(tmp_path, text):
    path = tmp_path / "scenario.yaml"
    path.write_text(f"settings: {{feedforward: {text}}}\n")
    with pytest.raises(ConfigError, match="field 'feedforward': expected true or false"):
        load_scenario(str(path))
    path.write_text(f"hardware: {{enabled: {text}}}\n")
    with pytest.raises(ConfigError, match="field 'enabled': expected true or false"):
        load_scenario(str(path))


def test_a_count_over_its_cap_is_refused_while_the_file_is_parsed_not_after(tmp_path):
    """20,000 waypoints: refused at the 10,001st by the event count, before any value is built (issue 43)."""
    path = tmp_path / "waypoints.yaml"
    path.write_text("waypoints:\n" + "".join(f"  - {{xyz: [0, 0, 0.15], time: {k}}}\n" for k in range(20_000)))
    with pytest.raises(CdprError, match=r"a list at line 10002 holds more than 10000 items.*waypoints"):
        load_waypoints(str(path))
    robot = tmp_path / "robot.yaml"
    robot.write_text("name: big\nnotes: [" + ", ".join("1" for _ in range(30_000)) + "]\n")
    with pytest.raises(CdprError, match=r"holds more than 20000 values \(at line 2\)"):
        CableRobot.load(str(robot))


@pytest.mark.parametrize("text", ["x: [" * 40 + "]" * 40, "x: " + "{a: " * 40 + "1" + "}" * 40])
def test_deep_nesting_is_refused_by_the_event_count(tmp_path, text):
    path = tmp_path / "robot.yaml"
    path.write_text(text + "\n")
    with pytest.raises(CdprError, match="nested deeper than 32 levels"):
        CableRobot.load(str(path))
