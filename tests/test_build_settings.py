"""The build's settings are settings (issue 40, item 3): a plan's typed ``build:`` section and the build
command's flags, over the brick size's defaults, checked like every other setting."""

from __future__ import annotations

import pytest
import yaml

from cdpr_drake.cli import main
from cdpr_drake.common.errors import PlanError
from cdpr_drake.construction import load_plan
from cdpr_drake.construction.build_settings import BUILD_RANGES, FULL_SIZE_SETTINGS, BuildSettings
from cdpr_drake.construction.plan import default_plan_path
from cdpr_drake.construction.sequence import plan_build, settings_for
from cdpr_drake.model.robot import CableRobot


def plan_file(tmp_path, build) -> str:
    data = yaml.safe_load(open(default_plan_path()).read())
    data["build"] = build
    path = tmp_path / "plan.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_every_build_setting_has_a_range():
    assert set(BUILD_RANGES) == set(BuildSettings.__dataclass_fields__)


def test_a_plans_build_section_lays_its_settings_over_the_brick_sizes_defaults(tmp_path):
    plan = load_plan(plan_file(tmp_path, {"tool_length": 0.09, "speed": 0.2, "winch_speed": None}))
    settings = settings_for(plan)
    assert settings.tool_length == 0.09 and settings.speed == 0.2 and settings.winch_speed is None
    assert settings.acceleration == BuildSettings().acceleration  # the rest: the 1:5 brick's defaults
    sequence = plan_build(CableRobot.load("seed"), plan, layers=1)
    assert sequence.settings.tool_length == 0.09
    assert settings_for(load_plan("examples/plan_house_full.yaml")) == FULL_SIZE_SETTINGS  # no section: by size
    flagged = plan.with_build(settle_time=0.9)
    assert settings_for(flagged).settle_time == 0.9 and settings_for(flagged).tool_length == 0.09


@pytest.mark.parametrize(
    ("build", "message"),
    [
        ({"tool_lenght": 0.1}, r"build: field 'tool_lenght': unknown field \(did you mean 'tool_length'\?\)"),
        ({"speed": -1.0}, r"build: speed: -1 .*out of range"),
        ({"speed": 0.0}, r"build: speed"),
        ({"settle_time": "long"}, r"build: settle_time: expected a number"),
        ({"tool_length": None}, r"build: tool_length: expected a number"),
        ([1, 2], r"build: expected a mapping"),
    ],
)
def test_a_bad_build_section_is_one_error_naming_it(tmp_path, build, message):
    with pytest.raises(PlanError, match=message):
        load_plan(plan_file(tmp_path, build))


def test_the_build_flags_are_checked_before_anything_is_planned(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["build", "--tool-length", "-0.1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--tool-length: tool_length: -0.1" in err and "out of range" in err
    assert main(["build", "--speed", "500", "--out", str(tmp_path / "out2")]) == 2
    assert "--speed: speed: 500" in capsys.readouterr().err
    assert not out.exists()  # refused before the output folder is claimed
    with pytest.raises(SystemExit):
        main(["build", "--help"])
    text = capsys.readouterr().out
    for flag in ("--tool-length", "--speed", "--acceleration", "--settle-time", "--tension-margin"):
        assert flag in text
