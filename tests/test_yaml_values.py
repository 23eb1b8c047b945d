"""YAML values PyYAML cannot build, and files that are not regular files: one error naming the file (issue 26)."""

from __future__ import annotations

import os

import pytest

from cdpr_drake import CableRobot
from cdpr_drake.common.errors import CdprError
from cdpr_drake.construction import load_plan
from cdpr_drake.experiments.spec import load_spec
from cdpr_drake.planning.waypoints import load_waypoints
from cdpr_drake.settings.scenario import load_scenario
from cdpr_drake.settings.simulation import load_config

LOADERS = {
    "robot": CableRobot.load,
    "settings": load_config,
    "waypoints": load_waypoints,
    "plan": load_plan,
    "sweep": load_spec,
    "scenario": load_scenario,
}
BAD_VALUES = [
    ("name: 2024-02-30\n", "is not a valid timestamp"),
    ("kp: 2024-13-01\n", "is not a valid timestamp"),
    ("x: !!timestamp x\n", "is not a valid timestamp"),
    ("x: !!int abc\n", "is not a valid int"),
    ("x: !!int ''\n", "is not a valid int"),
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
