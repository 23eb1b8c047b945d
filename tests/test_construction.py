"""Construction: plans, the bond, the build sequence and its checks (no simulation here).

Hand counts use a 40 x 19 x 12 mm brick and a 2 mm joint, so the bond's
module is M = 42 mm and a wall w = 19 mm wide; the dimensions are chosen in
whole modules so that every count can be done on paper (see each test).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr_drake.common.errors import PlanError
from cdpr_drake.construction import lay_bricks, load_plan, plan_from_dict
from cdpr_drake.construction.checks import check_build, segments_hit_boxes
from cdpr_drake.construction.layout import head_joints, overlapping_pairs, unsupported
from cdpr_drake.construction.plan import default_plan_path
from cdpr_drake.construction.sequence import BuildSettings, plan_build
from cdpr_drake.model.robot import CableRobot

BRICK = {"length": 0.040, "width": 0.019, "height": 0.012}
L, J, W = 0.040, 0.002, 0.019
M = L + J
HALF = (L - J) / 2  # a half bat, 19 mm


def plan(walls, **extra):
    return plan_from_dict({"brick": BRICK, "mortar_joint": J, "walls": walls, **extra}, "test plan")


def lengths(course):
    return sorted(round(b.length, 6) for b in course.bricks)


@pytest.fixture(scope="module")
def house():
    return load_plan("examples/plan_house.yaml")


@pytest.fixture(scope="module")
def seed():
    return CableRobot.preset("seed")


# ------------------------------------------------------------------ counts
def test_straight_wall_counts():
    # 3M - j = 124 mm: layer 1 is three whole bricks; layer 2, shifted half a
    # module, is a half bat, two bricks and a half bat.
    courses = lay_bricks(plan([{"points": [[0, 0], [3 * M - J, 0]]}]))
    assert [len(c.bricks) for c in courses] == [3, 4]
    assert_allclose(lengths(courses[0]), [L, L, L])
    assert_allclose(lengths(courses[1]), [HALF, HALF, L, L])


def test_l_corner_counts():
    # x leg a = 114.5 mm runs through in layer 1 (to the outer face, a + w/2 =
    # 3M - j): 3 bricks; the y leg b = 93.5 mm butts (b - w/2 - j = 2M - j): 2.
    # Layer 2 swaps them: x leg 103 mm (half bat + 2), y leg 103 mm (2 + half bat).
    a, b = 3 * M - J - W / 2, 2 * M - J + W / 2 + J
    courses = lay_bricks(plan([{"points": [[0, 0], [a, 0], [a, b]]}]))
    assert [len(c.bricks) for c in courses] == [5, 6]
    assert_allclose(lengths(courses[0]), [L] * 5)
    assert_allclose(lengths(courses[1]), [HALF, HALF, L, L, L, L])


def test_closed_rectangle_counts():
    # x sides 147 mm run through in layer 1 (4 bricks each), y sides 105 mm butt
    # (2 each); in layer 2 the x sides butt (3) and the y sides run through (3).
    A, B = 4 * M - J - W, 2 * M - J + W + 2 * J
    courses = lay_bricks(plan([{"points": [[0, 0], [A, 0], [A, B], [0, B]], "closed": True}]))
    assert [len(c.bricks) for c in courses] == [12, 12]
    assert all(abs(b.length - L) < 1e-9 for c in courses for b in c.bricks)  # no cut brick at all


def test_wall_with_a_door_counts():
    # 5M - j = 208 mm with a door from 82 to 126 mm (one module plus a joint):
    # layer 1, two whole bricks each side; layer 2, half bat + brick + half bat each side.
    courses = lay_bricks(
        plan([{"points": [[0, 0], [5 * M - J, 0]], "openings": [{"start": 2 * M - J, "width": M + J}]}])
    )
    assert [len(c.bricks) for c in courses] == [4, 6]
    for c in courses:  # nothing inside the door
        x = np.array([[b.center[0] - b.length / 2, b.center[0] + b.length / 2] for b in c.bricks])
        assert np.all((x[:, 1] <= 2 * M - J + 1e-9) | (x[:, 0] >= 3 * M - 1e-9))


def test_layers_parameter(house):
    courses = lay_bricks(house, layers=3)
    assert len(courses) == 3
    assert_allclose([c.z_bottom for c in courses], [0.0, 0.014, 0.028])
    assert len(courses[2].bricks) == len(courses[0].bricks)  # odd layers repeat the bond of the first


# ------------------------------------------------------------------- bond
def test_head_joints_are_staggered_on_every_wall(house):
    courses = lay_bricks(house)
    for seg in house.segments:
        j1 = head_joints(courses[0], seg, J)
        j2 = head_joints(courses[1], seg, J)
        assert j1.size and j2.size, seg.label
        gap = np.abs(j2[:, None] - j1[None, :]).min(axis=1)
        # Shifted by half a module (21 mm) wherever both courses have a joint.
        assert gap.min() >= L / 4, f"{seg.label}: head joints {gap.min() * 1e3:.1f} mm apart"
        assert_allclose(np.median(gap), M / 2, atol=1e-9)


def test_corners_interlock(house):
    # At the front-left corner, layer 1's front wall runs through (its brick reaches x = -0.146)
    # and layer 2's side wall does (its brick reaches y = -0.104).
    courses = lay_bricks(house)
    x0, y0, half = -0.1365, -0.0945, W / 2

    def extent(course, segment, axis):
        bricks = [b for b in course.bricks if b.wall == 0 and b.segment == segment]
        return min(b.center[axis] - b.length / 2 for b in bricks), max(b.center[axis] + b.length / 2 for b in bricks)

    assert_allclose(extent(courses[0], 0, 0)[0], x0 - half)  # front wall to the outer face
    assert_allclose(extent(courses[0], 3, 1)[0], y0 + half + J)  # side wall butts against it
    assert_allclose(extent(courses[1], 0, 0)[0], x0 + half + J)  # and the other way round
    assert_allclose(extent(courses[1], 3, 1)[0], y0 - half)


def test_no_two_bricks_overlap_and_every_brick_is_supported(house):
    courses = lay_bricks(house, layers=3)
    for c in courses:
        assert overlapping_pairs(c.bricks) == []
    for lower, upper in zip(courses[:-1], courses[1:], strict=True):
        assert unsupported(upper.bricks, lower.bricks, J) == []


def test_checks_catch_overlap_and_overhang():
    courses = lay_bricks(plan([{"points": [[0, 0], [3 * M - J, 0]]}]))
    a, b = courses[0].bricks[:2]
    moved = type(a)(0, 9, 0, 0, b.center - [0.005, 0, 0], b.yaw, b.length, b.width, b.height)
    assert overlapping_pairs([a, moved]) == [(0, 1)]
    hanging = type(a)(1, 0, 0, 0, courses[0].bricks[-1].center + [0.03, 0, 0.014], 0.0, L, W, 0.012)
    assert unsupported([hanging], courses[0].bricks, J) == [0]


# ------------------------------------------------------------- bad plans
@pytest.mark.parametrize(
    ("walls", "message"),
    [
        ([{"points": [[0, 0], [0.03, 0]]}], "shorter than a brick"),
        ([{"points": [[0, 0], [0.2, 0], [0.2, 0.1], [0.1, -0.05]]}], "crosses itself"),
        ([{"points": [[0, 0], [0.2, 0]]}, {"points": [[0.1, -0.05], [0.1, 0.05]]}], "wall 0 and wall 1 cross"),
        ([{"points": [[0, 0], [0.2, 0], [0.3, 0.1]]}], "meet at 45.0 deg"),
        ([{"points": [[0, 0], [0.2, 0]], "openings": [{"start": 0.01, "width": 0.05}]}], "a brick length"),
        ([{"points": [[0, 0], [0.2, 0]], "openings": [{"start": 0.15, "width": 0.1}]}], "within one straight run"),
        ([{"points": [[0, 0], [0.2, 0]]}, {"points": [[0.2, 0], [0.3, 0]]}], "meet in a straight line"),
        ([{"points": [[0, 0], [0.2, 0]], "height": 3}], "field 'height': unknown field"),
        ([{"points": [[0, 0]]}], "at least 2 points"),
    ],
)
def test_bad_plans_are_one_clear_error(walls, message):
    with pytest.raises(PlanError, match=message):
        plan(walls)


def test_bad_brick_and_file_errors(tmp_path):
    with pytest.raises(PlanError, match="brick width"):
        plan_from_dict({"brick": {**BRICK, "width": 0.05}, "mortar_joint": J, "walls": [{"points": [[0, 0], [1, 0]]}]})
    with pytest.raises(PlanError, match="field 'mortar_joint': missing"):
        plan_from_dict({"brick": BRICK, "walls": []})
    bad = tmp_path / "bad.yaml"
    bad.write_text("brick: [1, 2\n")
    with pytest.raises(PlanError, match="bad.yaml: not valid YAML at line 2"):
        load_plan(str(bad))


def test_walls_outside_the_workspace_name_the_wall_and_point(seed):
    far = plan([{"points": [[-0.05, 0.0], [0.05, 0.0]]}, {"points": [[0.0, 0.05], [0.0, 0.21]], "name": "annex"}])
    with pytest.raises(PlanError, match=r"wall 1 \('annex'\) point 1 \(0.0000, 0.2100\) m is outside"):
        plan_build(seed, far)


def test_supply_must_be_reachable_and_clear(seed):
    wall = [{"points": [[-0.06, 0.0], [0.06, 0.0]]}]
    with pytest.raises(PlanError, match="supply .* outside"):
        plan_build(seed, plan(wall, supply=[0.3, 0.2]))
    with pytest.raises(PlanError, match="too close to a brick"):
        plan_build(seed, plan(wall, supply=[0.0, 0.01]))


# -------------------------------------------------------------- sequence
@pytest.fixture(scope="module")
def short(seed):
    """A straight wall of 7 bricks in two layers, the feeder beside it."""
    return plan_build(seed, plan([{"points": [[-0.06, 0.0], [0.06, 0.0]]}], supply=[0.19, 0.0]))


def test_sequence_picks_and_releases_every_brick_in_order(short):
    assert len(short.bricks) == 7
    assert np.all(short.pick_times < short.release_times)
    assert np.all(short.release_times[:-1] < short.pick_times[1:])
    # At each release the plan holds the brick exactly where the layout puts it.
    for b, t in zip(short.bricks, short.release_times, strict=True):
        pose = short.trajectory.value(t).ravel()
        assert_allclose(pose[:3] + short.p_PoBo_P, b.center, atol=1e-12)
    # A mortar bead along the first course, before the second course's first brick.
    assert len(short.beads) == 1 and short.beads[0].t_end < short.pick_times[3]
    assert_allclose(short.mortar_length, 0.12)


def test_payload_schedule_follows_the_picks(short):
    t = np.r_[short.pick_times[0] - 0.01, (short.pick_times[0] + short.release_times[0]) / 2, short.release_times[0]]
    mass, p = short.payload.at(t)
    cut = short.bricks[0].length / L
    assert_allclose(mass, [0.0, 1900 * L * W * 0.012 * cut, 0.0])
    assert_allclose(p[1], short.p_PoBo_P)


def test_every_move_passes_the_checker(seed, short):
    check = check_build(seed, short)
    assert check.ok, check.summary()
    assert check.cable_hits == 0
    assert check.min_carried_clearance >= J - 1e-9  # the bed joint under the placed brick
    assert seed.f_min.min() <= check.min_tension and check.max_tension <= seed.f_max.max()


def test_too_fast_a_build_is_reported_with_its_brick(seed):
    fast = BuildSettings(speed=3.0, acceleration=60.0, min_move_time=0.05)
    wall = plan([{"points": [[-0.06, 0.0], [0.06, 0.0]]}], supply=[0.19, 0.0], layers=1)
    seq = plan_build(seed, wall, fast, timing="hand")
    check = check_build(seed, seq)
    assert not check.ok
    assert any("layer 1 brick" in p and ("following error" in p or "slack" in p) for p in check.problems)
    # Timed optimally, the same settings' winch limits and tension margin hold (their hand speeds do not apply).
    optimal = plan_build(seed, wall, fast)
    assert check_build(seed, optimal).ok
    assert optimal.duration < plan_build(seed, wall, timing="hand").duration


def test_timing_choices(seed):
    wall = plan([{"points": [[-0.06, 0.0], [0.06, 0.0]]}], supply=[0.19, 0.0], layers=1)
    with pytest.raises(PlanError, match="timing: expected optimal or hand"):
        plan_build(seed, wall, timing="fast")
    with pytest.raises(PlanError, match="no winch_speed and winch_acceleration"):
        plan_build(seed, wall, BuildSettings(winch_speed=None), timing="optimal")
    assert plan_build(seed, wall, BuildSettings(winch_speed=None)).duration == pytest.approx(
        plan_build(seed, wall, timing="hand").duration
    )  # no winch limits: by hand


def test_low_travel_is_caught_as_a_collision(seed):
    low = BuildSettings(clearance=-0.02)  # travel with the carried brick 20 mm too low
    # The feeder at -x: each brick travels over the ones laid before it.
    seq = plan_build(seed, plan([{"points": [[-0.06, 0.0], [0.06, 0.0]]}], supply=[-0.19, 0.0]), low)
    check = check_build(seed, seq)
    assert any("dips" in p for p in check.problems)


def test_segment_box_intersection():
    centre, half = np.zeros((1, 3)), np.array([[0.02, 0.01, 0.006]])
    A = np.array([[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.01], [0.0, 0.0, 1.0], [-1.0, -1.0, 0.0]])
    B = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.01], [0.0, 0.0, 0.005], [-0.5, -1.0, 0.0]])
    hit = segments_hit_boxes(A, B, centre, np.zeros(1), half)[:, 0]
    assert hit.tolist() == [True, False, True, False]
    # Turned a quarter turn, the box is 20 mm long along y.
    turned = segments_hit_boxes(
        np.array([[0.0, 0.015, -1.0]]), np.array([[0.0, 0.015, 1.0]]), centre, [np.pi / 2], half
    )
    assert turned[0, 0]


# -------------------------------------------------------------------- DXF
def test_a_dxf_drawing_gives_the_same_house_as_the_yaml_plan(tmp_path, house):
    ezdxf = pytest.importorskip("ezdxf", reason="ezdxf (the 'dxf' extra) is not installed")
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4  # millimetres
    msp = doc.modelspace()
    outer, inner = house.walls
    msp.add_lwpolyline(1e3 * outer.points, close=True, dxfattribs={"layer": "WALLS"})
    msp.add_line(*(1e3 * inner.points), dxfattribs={"layer": "WALLS"})
    door = outer.openings[0]
    msp.add_line((1e3 * (outer.points[0, 0] + door.start), 1e3 * outer.points[0, 1]),
                 (1e3 * (outer.points[0, 0] + door.start + door.width), 1e3 * outer.points[0, 1]),
                 dxfattribs={"layer": "DOORS"})  # fmt: skip
    msp.add_text("not a wall", dxfattribs={"layer": "WALLS"})
    doc.saveas(tmp_path / "house.dxf")
    (tmp_path / "plan.yaml").write_text(
        "brick: {length: 0.040, width: 0.019, height: 0.012}\nmortar_joint: 0.002\n"
        "dxf: {file: house.dxf, wall_layer: WALLS, door_layer: DOORS}\n"
    )
    drawn = load_plan(str(tmp_path / "plan.yaml"))
    a, b = lay_bricks(house), lay_bricks(drawn)
    for ca, cb in zip(a, b, strict=True):
        assert_allclose(
            sorted(map(tuple, (x.center for x in ca.bricks))), sorted(map(tuple, (x.center for x in cb.bricks)))
        )


def test_dxf_errors_name_the_problem(tmp_path):
    ezdxf = pytest.importorskip("ezdxf", reason="ezdxf (the 'dxf' extra) is not installed")
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 0  # unitless
    doc.modelspace().add_line((0, 0), (100, 0))
    doc.modelspace().add_line((0, 50), (30, 50), dxfattribs={"layer": "DOORS"})
    doc.saveas(tmp_path / "wall.dxf")
    base = {"brick": BRICK, "mortar_joint": J}
    with pytest.raises(PlanError, match="does not say its units"):
        plan_from_dict({**base, "dxf": {"file": "wall.dxf"}}, "p", str(tmp_path))
    with pytest.raises(
        PlanError, match=r"door 0 \(layer DOORS\): from \[0.0, 0.05\] to \[0.03, 0.05\] m lies on no wall"
    ):
        plan_from_dict({**base, "dxf": {"file": "wall.dxf", "units": "mm"}}, "p", str(tmp_path))
    with pytest.raises(PlanError, match="no such file"):
        plan_from_dict({**base, "dxf": {"file": "missing.dxf"}}, "p", str(tmp_path))


def test_a_wall_ending_in_a_door_is_refused():
    square = {"points": [[0, 0], [0.25, 0], [0.25, 0.25], [0, 0.25]], "closed": True}
    walls = [{**square, "openings": [{"start": 0.1, "width": 0.03}]}, {"points": [[0.125, 0], [0.125, 0.25]]}]
    with pytest.raises(
        PlanError, match=r"wall 1 ends at \(0.1250, 0.0000\) m less than 0.0215 m from wall 0 opening 0"
    ):
        lay_bricks(plan(walls))


@pytest.mark.slow
def test_the_default_house_timed_optimally_is_at_least_30_percent_faster(seed):
    """Issue 30: the seed's default house, every move timed within the winch limits and the tension margin."""
    house = load_plan(default_plan_path())
    optimal, hand = plan_build(seed, house), plan_build(seed, house, timing="hand")
    assert optimal.duration <= 0.7 * hand.duration  # 182 s against 326 s
    assert [m.kind for m in optimal.moves] == [m.kind for m in hand.moves]  # the same moves, faster
    approach = [m for m in optimal.moves if m.kind == "approach"][0]
    d = float(np.linalg.norm(approach.pose1[:3] - approach.pose0[:3]))
    assert d / (approach.t1 - approach.t0) <= optimal.settings.approach_speed  # the slow approach stays slow


def test_a_move_no_timing_can_hold_is_named(seed):
    wall = plan([{"points": [[-0.06, 0.0], [0.06, 0.0]]}], supply=[0.19, 0.0], layers=1)
    weak = seed.replace(torque_max=np.full(8, 0.05))  # drums that hold 5 N: no tensions hold the platform
    with pytest.raises(
        PlanError,
        match=r"^layer 1 brick 0 \(wall 0 segment 0\) descend_pick: timing the move: path: the tensions cannot hold",
    ):
        plan_build(weak, wall)
