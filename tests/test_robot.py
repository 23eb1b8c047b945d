"""The robot model, its presets, YAML files and CASPR imports."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr_drake import CableRobot, RobotFileError, RobotModelError, jacobian
from cdpr_drake.cli import main

SEED = CableRobot.preset("seed")


def test_robot_from_anchors_alone_has_defaults():
    robot = CableRobot(SEED.frame_anchors, SEED.platform_anchors)
    assert robot.n_cables == 8
    assert robot.f_min.shape == (8,) and np.all(robot.f_min < robot.f_max)
    assert robot.mass > 0
    assert robot.cable_names == tuple(f"cable_{i}" for i in range(8))


def test_seed_geometry_matches_the_paper():
    # 660 x 480 x 300 mm frame, pulleys on the centre lines of 20 mm beams.
    U = SEED.frame_anchors
    assert_allclose(np.abs(U[:, :2]), np.tile([0.320, 0.230], (8, 1)), atol=1e-15)
    assert_allclose(U[:4, 2], 0.290) and assert_allclose(U[4:, 2], 0.010)
    # 60 x 46 x 41 mm end effector; every cable to its nearest corner.
    assert_allclose(np.abs(SEED.platform_anchors), np.tile([0.030, 0.023, 0.0205], (8, 1)))
    assert np.all(np.sign(SEED.platform_anchors) == np.sign(U - [0, 0, 0.15]))


def test_six_cables_allowed_but_not_redundant():
    robot = CableRobot(SEED.frame_anchors[:6], SEED.platform_anchors[:6])
    assert robot.redundancy == 0


def test_crossed_seed_is_better_conditioned():
    def cond(robot):
        s = np.linalg.svd(jacobian(robot, robot.home_pose), compute_uv=False)
        return s[0] / s[-1]

    assert cond(CableRobot.preset("seed_crossed")) < cond(SEED) / 5


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(frame_anchors=np.zeros((5, 3)), platform_anchors=np.zeros((5, 3))), "at least 6 cables"),
        (dict(platform_anchors=np.zeros((8, 2))), "platform_anchors.*shape"),
        (dict(f_min=80.0), "f_min"),
        (dict(mass=-1.0), "mass"),
        (dict(mass=np.nan), "non-finite"),
        (dict(pulley_radii=-0.01), "pulley_radii.*out of range"),
        (
            dict(
                frame_anchors=np.r_[SEED.frame_anchors[:7], SEED.frame_anchors[:1]],
                platform_anchors=np.r_[SEED.platform_anchors[:7], SEED.platform_anchors[:1]],
            ),
            "coincident",
        ),
        (dict(cable_names=["a"] * 8), "unique"),
    ],
)
def test_invalid_robot_is_rejected_with_the_field(changes, match):
    with pytest.raises(RobotModelError, match=match):
        SEED.replace(**changes)


def test_yaml_round_trip(tmp_path):
    path = tmp_path / "seed.yaml"
    SEED.to_yaml(str(path))
    back = CableRobot.from_yaml(str(path))
    for name in ("frame_anchors", "platform_anchors", "f_min", "f_max", "I_PPcm_P", "home_pose", "cable_EA"):
        assert_allclose(getattr(back, name), getattr(SEED, name), atol=1e-15)
    assert back.cable_names == SEED.cable_names and back.mass == SEED.mass and back.name == "seed"


def _write(tmp_path, text: str) -> str:
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    return str(path)


_ANCHORS = (
    "frame_anchors: [[1,1,1],[-1,1,1],[-1,-1,1],[1,-1,1],[1,1,0],[-1,1,0],[-1,-1,0],[1,-1,0]]\n"
    "platform_anchors: [[.1,.1,.1],[-.1,.1,.1],[-.1,-.1,.1],[.1,-.1,.1],"
    "[.1,.1,-.1],[-.1,.1,-.1],[-.1,-.1,-.1],[.1,-.1,-.1]]\n"
)


@pytest.mark.parametrize(
    "text, match",
    [
        ("frame_anchors: [[0,0,0]]\nplatform_anchors: [[0,0,0]]\n", "at least 6 cables"),
        (_ANCHORS + "mass: .nan\n", "field 'mass': contains a non-finite"),
        (_ANCHORS + "f_min: 50\nf_max: 10\n", "field 'f_min'"),
        (_ANCHORS + "colour: red\n", "field 'colour': unknown field"),
        (_ANCHORS.replace("[1,-1,0]]", "[1,-1,0],[2,2,2]]"), "platform_anchors.*shape"),
        ("frame_anchors: [1, 2\n", "not valid YAML"),
        ("- just a list\n", "expected a mapping"),
        ("platform_anchors: []\n", "field 'frame_anchors': missing"),
        (_ANCHORS + "mass: !!python/object:os.system ls\n", "not valid YAML"),
    ],
)
def test_bad_yaml_gives_one_line_naming_file_and_field(tmp_path, text, match):
    path = _write(tmp_path, text)
    with pytest.raises(RobotFileError, match=match) as info:
        CableRobot.from_yaml(path)
    message = str(info.value)
    assert message.startswith(path) and "\n" not in message


def test_cli_info_bad_file_prints_one_error_line(tmp_path, capsys):
    path = _write(tmp_path, _ANCHORS + "f_min: 50\nf_max: 10\n")
    assert main(["info", "--robot", path]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "f_min" in err[0]


def test_cli_info_prints_conditioning(capsys):
    assert main(["info", "--robot", "seed"]) == 0
    out = capsys.readouterr().out
    cond = np.linalg.cond(jacobian(SEED, SEED.home_pose))
    assert f"condition number {cond:.4g}" in out


# ------------------------------------------------------------------ CASPR XML
def _caspr_anchors(cables_xml: str, set_id: str | None = None):
    """Anchors read straight from the XML, independently of the importer."""
    root = ET.parse(cables_xml).getroot()
    set_id = set_id or root.get("default_cable_set")
    cable_set = next(s for s in root.findall("cable_set") if s.get("id") == set_id)
    U, S = [], []
    for cable in cable_set:
        for att in cable.find("attachments"):
            if att.tag == "base_rotating_pulley":
                U.append([float(v) for v in att.findtext("fixed_location").split()])
            elif att.findtext("link").strip() == "0":
                U.append([float(v) for v in att.findtext("location").split()])
            else:
                S.append([float(v) for v in att.findtext("location").split()])
    return np.array(U), np.array(S)


def _model_files(caspr_dir: str):
    for folder in sorted(os.listdir(caspr_dir)):
        path = os.path.join(caspr_dir, folder)
        if os.path.isdir(path):
            names = sorted(os.listdir(path))
            yield os.path.join(path, names[0]), os.path.join(path, names[1])


def test_caspr_imports_reproduce_the_anchors_of_every_model(caspr_dir):
    models = list(_model_files(caspr_dir))
    assert len(models) >= 10
    for bodies, cables in models:
        if "MACARM" in bodies:
            continue  # attachment_reference="com": checked below
        robot = CableRobot.from_caspr(bodies, cables)
        U, S = _caspr_anchors(cables)
        assert_allclose(robot.frame_anchors, U, atol=0, err_msg=cables)
        assert_allclose(robot.platform_anchors, S, atol=0, err_msg=cables)


def test_caspr_ipanema2_values(caspr_dir):
    robot = CableRobot.preset("ipanema2")
    assert robot.n_cables == 8 and robot.mass == 10.0
    assert_allclose(robot.frame_anchors[0], [-4.0, 3.0, 5.0])
    assert_allclose(robot.platform_anchors[0], [-0.65, 0.125, 0.25])
    assert_allclose(robot.f_max, 200.0)
    assert_allclose(robot.p_PoPcm_P, [0, 0, 0.5])
    assert_allclose(robot.home_pose, [0, 0, 3.0, 0, 0, 0])


def test_caspr_com_reference_shifts_platform_anchors(caspr_dir):
    bodies, cables = next(m for m in _model_files(caspr_dir) if "MACARM" in m[0])
    robot = CableRobot.from_caspr(bodies, cables)
    _, S = _caspr_anchors(cables)
    assert_allclose(robot.platform_anchors, S + robot.p_PoPcm_P)


def test_caspr_rotating_pulleys(caspr_dir):
    folder = os.path.join(caspr_dir, "CAROCA")
    robot = CableRobot.from_caspr(
        os.path.join(folder, "CAROCA_bodies.xml"), os.path.join(folder, "CAROCA_cables.xml"), "with_rotating_pulleys"
    )
    assert_allclose(robot.pulley_radii, 0.045)
    assert_allclose(robot.pulley_axes, np.tile([0, 0, 1.0], (8, 1)))


def test_caspr_unknown_cable_set_names_the_choices(caspr_dir):
    folder = os.path.join(caspr_dir, "IPAnema_2")
    with pytest.raises(RobotFileError, match="IROS_CASPR_2016"):
        CableRobot.from_caspr(
            os.path.join(folder, "IPAnema_2_bodies.xml"), os.path.join(folder, "IPAnema_2_cables.xml"), "nope"
        )


def test_an_inertia_drake_would_refuse_is_refused_by_the_robot_model_with_the_rule():
    """The triangle rule matches Drake's SpatialInertia::IsPhysicallyValid on random inertias."""
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    from cdpr_drake.model.presets import PRESETS

    fields = PRESETS["seed"]()
    rng = np.random.default_rng(7)
    agree = refused = 0
    for _ in range(300):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        moments = rng.uniform(0.01, 1.0, 3) * 1e-4
        I = Q @ np.diag(moments) @ Q.T
        I = (I + I.T) / 2
        G = RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
        drake_ok = (
            G.CouldBePhysicallyValid()
            and SpatialInertia.MakeFromCentralInertia(fields["mass"], np.zeros(3), G).IsPhysicallyValid()
        )
        try:
            CableRobot(**{**fields, "I_PPcm_P": I})
            ours = True
        except RobotModelError as e:
            assert "triangle inequality" in str(e)
            ours = False
        agree += ours == drake_ok
        refused += not ours
    assert agree == 300 and 30 < refused < 270
    with pytest.raises(RobotModelError, match=r"I_PPcm_P.*break the triangle inequality"):
        CableRobot(**{**fields, "I_PPcm_P": np.diag([1e-4, 1e-4, 5e-4])})


@pytest.mark.parametrize(
    "name, value", [("cable_EA", 1e-320), ("rotor_inertia", 1e-300), ("spool_radius", 1e-9), ("mass", 1e-320)]
)
def test_a_positive_field_at_the_edge_of_float_arithmetic_is_refused(name, value):
    """A subnormal EA or rotor used to end in Drake's isfinite failure, a hung cable-step design or a
    LinAlgError; now it is the robot file's error naming the field and its least value."""
    from cdpr_drake.model.presets import PRESETS

    with pytest.raises(RobotModelError, match=rf"field '{name}': must be positive and at least"):
        CableRobot(**{**PRESETS["seed"](), name: value})


def _robot_file_table() -> dict[str, list[str]]:
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "robots.md")
    text = open(path, encoding="utf-8").read()
    section = text[text.index("## The robot file") :]
    section = section[: section.index("\n## ", 5)]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 7 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = cells[1:]
    return rows


def test_the_robot_file_table_in_the_docs_matches_the_model_field_for_field():
    import dataclasses

    from cdpr_drake.model.robot import POSITIVE_MIN, RANGES

    table = _robot_file_table()
    fields = {f.name for f in dataclasses.fields(CableRobot)} - {"extra", "derived_fields"}
    assert set(table) == fields
    for name, (shape, unit, bounds, least, default, _) in table.items():
        if name in RANGES and name != "home_pose":
            lo, hi, want_unit = RANGES[name]
            assert bounds == f"[{lo:g}, {hi:g}]", name
            assert unit == (want_unit or "-"), name
        assert least == (f"{POSITIVE_MIN[name]:g}" if name in POSITIVE_MIN else "-"), name
        assert shape and default, name


def test_the_complete_example_robot_file_holds_every_field_and_is_the_minimal_one():
    import dataclasses

    import yaml

    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    complete = os.path.join(here, "examples", "robot_complete.yaml")
    with open(complete, encoding="utf-8") as f:
        written = set(yaml.safe_load(f))
    assert written == {f.name for f in dataclasses.fields(CableRobot)} - {"extra", "derived_fields"}
    a = CableRobot.from_yaml(os.path.join(here, "examples", "robot_minimal.yaml"))
    b = CableRobot.from_yaml(complete)
    assert b.derived_fields == ()  # nothing left to size
    for name in ("cable_EA", "spool_radius", "rotor_inertia", "torque_max", "I_PPcm_P", "frame_box", "home_pose"):
        assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-9, atol=1e-12, err_msg=name)


def test_a_home_pose_given_as_a_list_is_refused_with_the_form_to_write(tmp_path):
    path = tmp_path / "robot.yaml"
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    text = open(os.path.join(here, "examples", "robot_minimal.yaml"), encoding="utf-8").read()
    path.write_text(
        text.replace("home_pose: {xyz: [0.0, 0.0, 0.75], rpy_deg: [0.0, 0.0, 0.0]}", "home_pose: [0, 0, 0.75, 0, 0, 0]")
    )
    with pytest.raises(
        RobotFileError, match=r"home_pose': expected \{xyz: \[x, y, z\], rpy_deg: \[roll, pitch, yaw\]\}"
    ):
        CableRobot.from_yaml(str(path))


@pytest.mark.parametrize("size", [0.01, 0.5, 20.0, 400.0])
def test_random_robots_build_over_the_whole_size_range_they_accept(size):
    from cdpr_drake.model.random_robots import KINDS, MAX_SIZE, random_robot

    for kind in KINDS:
        for seed in range(10):
            random_robot(np.random.default_rng(seed), 8, size, kind=kind, pulleys=bool(seed % 2))
    with pytest.raises(ValueError, match=r"size in \[0.01, 400\] m"):
        random_robot(np.random.default_rng(0), 8, MAX_SIZE * 1.5)


def test_irregular_robots_are_what_their_generator_says():
    from cdpr_drake.model.random_robots import irregular_robot

    for seed in range(6):
        robot = irregular_robot(np.random.default_rng(seed))
        again = irregular_robot(np.random.default_rng(seed))
        assert np.array_equal(robot.frame_anchors, again.frame_anchors)  # a seed is a robot
        weight = robot.mass * 9.81
        assert 7 <= robot.n_cables <= 12 and 1.0 <= robot.mass <= 10.0
        assert np.allclose(robot.f_min, 0.05 * weight, rtol=1e-3) and np.allclose(robot.f_max, 25 * weight, rtol=1e-3)
        lo, hi = robot.frame_box
        assert 0.5 - 1e-9 <= hi[0] - lo[0] <= 4.0 + 1e-9
        assert np.all(robot.frame_anchors >= lo - 1e-12) and np.all(robot.frame_anchors <= hi + 1e-12)
        upper = robot.frame_anchors[:, 2] >= 0.5 * hi[2]
        assert upper.sum() >= (robot.n_cables + 1) // 2  # half of them can hold the platform up
        plo, phi = robot.platform_box
        assert np.all(robot.platform_anchors >= plo - 1e-12) and np.all(robot.platform_anchors <= phi + 1e-12)


def test_info_warns_of_a_home_above_every_anchor_or_outside_their_footprint():
    from cdpr_drake.jobs.info import home_warnings, robot_summary

    for name in ("seed", "seed_crossed", "ipanema2", "cogiro", "building"):
        assert home_warnings(CableRobot.preset(name)) == [], name  # suspended cogiro hangs below its anchors
    seed = CableRobot.preset("seed")
    high = seed.replace(home_pose=[0.0, 0.0, 0.35, 0.0, 0.0, 0.0])  # the highest anchor is at 0.29 m
    (above,) = home_warnings(high)
    assert "home z 0.35 m is at or above every frame anchor (the highest at 0.29 m)" in above
    assert "warning: home z 0.35 m" in robot_summary(high)
    (outside,) = home_warnings(seed.replace(home_pose=[0.5, 0.0, 0.15, 0.0, 0.0, 0.0]))
    assert "outside the frame anchors' footprint" in outside
