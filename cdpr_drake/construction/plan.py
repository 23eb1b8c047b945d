"""Building plans: walls as centre-line polylines on the floor, door openings, brick and mortar.

Schema (YAML, safe loader; SI units: m, kg)::

    name: small_house
    brick: {length: 0.040, width: 0.019, height: 0.012, mass: 0.017}   # mass optional
    # or a standard format by name (:data:`BRICK_FORMATS`): brick: NF
    mortar_joint: 0.002         # head and bed joint thickness
    layers: 2                   # optional, default 2
    supply: [0.21, 0.0]         # optional: where the feeder presents bricks (x, y in W)
    build: {tool_length: 0.35, speed: 1.5, settle_time: 1.0}   # optional: any BuildSettings field
                                # over the brick size's defaults (cdpr_drake.construction.build_settings)
    walls:
      - name: outer             # optional
        points: [[-0.13, -0.09], [0.13, -0.09], [0.13, 0.09], [-0.13, 0.09]]
        closed: true
        openings: [{start: 0.05, width: 0.05}]   # along the wall from its first point

or, instead of (or besides) ``walls``, a drawing: ``dxf: {file: house.dxf,
wall_layer: WALLS, door_layer: DOORS, units: mm}`` (see :mod:`.dxf`).

The floor plane is the frame's z = 0 plane, in the world frame W. Walls
meet at right angles: L corners (a polyline's vertex, or two walls' ends)
and T junctions (a wall's end on another wall's side). A plan is checked on
loading: every error names the wall and the point.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import PlanError
from cdpr_drake.construction.build_settings import checked_build_settings
from cdpr_drake.construction.dxf import walls_from_dxf

BRICK_DENSITY = 1900.0  # kg/m^3, fired clay

BRICK_FORMATS: dict[str, dict[str, float]] = {
    # German formats (DIN 105-100 for clay, DIN V 106 / EN 771-2 for sand-lime), length x width x height (m)
    # and a typical mass (kg): solid clay bricks of about 1.8 t/m^3, sand-lime blocks of about 1.8 t/m^3 with
    # grip holes. docs/construction.md lists the sources.
    "DF": dict(length=0.240, width=0.115, height=0.052, mass=2.6),  # Dünnformat
    "NF": dict(length=0.240, width=0.115, height=0.071, mass=3.6),  # Normalformat
    "2DF": dict(length=0.240, width=0.115, height=0.113, mass=5.6),
    "sand_lime_8DF": dict(length=0.248, width=0.240, height=0.238, mass=24.0),  # a KS block, 8DF
    "imperial": dict(length=0.215, width=0.1025, height=0.065, mass=2.8),  # UK, BS EN 771-1
}
"""Standard brick formats a plan may name instead of giving the sizes: ``brick: NF``."""
TOLERANCE = 1e-6  # m: points closer than this are the same point

_TOP_KEYS = {"name", "brick", "mortar_joint", "layers", "supply", "walls", "dxf", "build"}
_BRICK_KEYS = {"length", "width", "height", "mass"}
_WALL_KEYS = {"name", "points", "closed", "openings"}
_OPENING_KEYS = {"start", "width"}


DEFAULT_PLAN = os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "examples", "plan_house.yaml"
)
"""The default plan, examples/plan_house.yaml of the checkout (the package is installed editable from it)."""


def default_plan_path() -> str:
    if not os.path.exists(DEFAULT_PLAN):
        raise PlanError(f"the default plan {DEFAULT_PLAN} is missing (not a checkout?): pass --plan FILE")
    return DEFAULT_PLAN


@dataclass(frozen=True)
class BrickSize:
    """A full brick: length along the wall, width across it, height (m); mass (kg)."""

    length: float
    width: float
    height: float
    mass: float


@dataclass(frozen=True)
class Opening:
    """A gap (door) of ``width`` (m) starting ``start`` (m) along the wall from its first point."""

    start: float
    width: float


@dataclass(frozen=True)
class Segment:
    """One straight run of a wall's centre line, from p0 to p1 (m, in W's floor plane)."""

    wall: int
    index: int
    p0: np.ndarray  # (2,)
    p1: np.ndarray  # (2,)
    start: float  # distance of p0 along the wall from its first point (m)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.p1 - self.p0))

    @property
    def direction(self) -> np.ndarray:
        """Unit vector (2,) from p0 to p1."""
        return (self.p1 - self.p0) / self.length

    @property
    def label(self) -> str:
        return f"wall {self.wall} segment {self.index}"


@dataclass(frozen=True)
class Wall:
    """A wall's centre line: points (K, 2) in W's floor plane (m), closed or open, with openings."""

    points: np.ndarray
    closed: bool = False
    openings: tuple[Opening, ...] = ()
    name: str = ""

    def segments(self, wall_index: int) -> list[Segment]:
        pts = np.vstack([self.points, self.points[:1]]) if self.closed else self.points
        out, start = [], 0.0
        for k in range(len(pts) - 1):
            seg = Segment(wall_index, k, pts[k], pts[k + 1], start)
            out.append(seg)
            start += seg.length
        return out

    @property
    def length(self) -> float:
        pts = np.vstack([self.points, self.points[:1]]) if self.closed else self.points
        return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


@dataclass(frozen=True)
class BuildingPlan:
    """What to build: walls, the brick, the mortar joint (m), the number of layers, the supply point, and
    how (``build``: the plan's build settings, ((name, value), ...) over its brick size's defaults,
    :func:`cdpr_drake.construction.sequence.settings_for`)."""

    brick: BrickSize
    mortar_joint: float
    walls: tuple[Wall, ...]
    layers: int = 2
    supply: np.ndarray | None = None  # (2,) m, or None: chosen by the build sequence
    name: str = "plan"
    build: tuple[tuple[str, float | None], ...] = ()
    segments: tuple[Segment, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        segs = [s for w, wall in enumerate(self.walls) for s in wall.segments(w)]
        object.__setattr__(self, "segments", tuple(segs))
        validate_geometry(self)

    @property
    def module(self) -> float:
        """Brick length plus one head joint (m): the bond's period along a wall."""
        return self.brick.length + self.mortar_joint

    @property
    def course_height(self) -> float:
        """Brick height plus one bed joint (m)."""
        return self.brick.height + self.mortar_joint

    def with_layers(self, layers: int) -> BuildingPlan:
        return BuildingPlan(self.brick, self.mortar_joint, self.walls, layers, self.supply, self.name, self.build)

    def with_build(self, **settings: float | None) -> BuildingPlan:
        """The plan with build settings laid over its own (checked as a plan's ``build:`` section is)."""
        merged = {**dict(self.build), **settings}
        build = checked_build_settings(merged, f"plan '{self.name}': build")
        return BuildingPlan(self.brick, self.mortar_joint, self.walls, self.layers, self.supply, self.name, build)


# ----------------------------------------------------------------- parsing
MAX_LAYERS = 200
"""The most layers a plan may have (a 200-course wall is a tower; beyond it a number is a typo)."""
MAX_POINTS = 100_000
"""The most wall points a plan (or its drawing) may have."""
MAX_BRICKS = 200_000
"""The most bricks a plan may need, all layers together (the build plans, checks and simulates each)."""


def _number(value, where: str, positive: bool = True, hi: float = 10.0, unit: str = "m") -> float:
    return input_checks.number(value, where, PlanError, 0.0, hi, unit, lo_open=positive)


def _mapping(value, keys: set[str], where: str, required: tuple[str, ...]) -> dict:
    return input_checks.mapping(value, where, PlanError, keys, required)


def _points(value, where: str) -> np.ndarray:
    limit = input_checks.MAX_COORDINATE
    if isinstance(value, list) and len(value) > MAX_POINTS:
        raise PlanError(f"{where}: {len(value)} points, more than the {MAX_POINTS} a plan may hold")
    return input_checks.array(value, f"{where} (a list of [x, y] points)", PlanError, (None, 2), -limit, limit, "m")


def _merge_collinear(pts: np.ndarray, closed: bool, where: str) -> np.ndarray:
    """Drops vertices where the wall goes straight on; duplicate points are an error."""
    for k in range(len(pts) - 1):
        if np.linalg.norm(pts[k + 1] - pts[k]) < TOLERANCE:
            raise PlanError(f"{where}: points {k} and {k + 1} are the same point")
    if closed and np.linalg.norm(pts[-1] - pts[0]) < TOLERANCE:
        raise PlanError(f"{where}: closed wall repeats its first point at the end; list each corner once")
    keep = []
    count = len(pts)
    for k in range(count):
        if not closed and k in (0, count - 1):
            keep.append(k)
            continue
        a, b, c = pts[k - 1], pts[k], pts[(k + 1) % count]
        u, v = b - a, c - b
        cross = u[0] * v[1] - u[1] * v[0]
        if abs(cross) < TOLERANCE * np.linalg.norm(u) * np.linalg.norm(v) and u @ v > 0:
            continue  # straight on
        keep.append(k)
    return pts[keep]


def plan_from_dict(data, source: str = "plan", base_dir: str = ".") -> BuildingPlan:
    """Builds and validates a plan from the schema's mapping; errors name ``source`` and the item.

    ``base_dir`` is where a ``dxf`` drawing's file name is relative to.
    """
    data = _mapping(data, _TOP_KEYS, source, ("brick", "mortar_joint"))
    if "dxf" in data:
        data = {
            **data,
            "walls": list(data.get("walls") or []) + walls_from_dxf(data["dxf"], base_dir, f"{source}: dxf"),
        }
    elif "walls" not in data:
        raise PlanError(f"{source}: missing field 'walls' (or 'dxf', a drawing of them)")
    brick_data = data["brick"]
    if isinstance(brick_data, str):
        if brick_data not in BRICK_FORMATS:
            raise PlanError(
                f"{source}: brick: unknown format {input_checks.short(brick_data)}; name one of "
                f"{', '.join(BRICK_FORMATS)} or give {{length, width, height, mass}}"
            )
        brick_data = BRICK_FORMATS[brick_data]
    b = _mapping(brick_data, _BRICK_KEYS, f"{source}: brick", ("length", "width", "height"))
    dims = [_number(b[k], f"{source}: brick {k}") for k in ("length", "width", "height")]
    mass = (
        _number(b["mass"], f"{source}: brick mass", hi=1e4, unit="kg")
        if "mass" in b
        else BRICK_DENSITY * float(np.prod(dims))
    )
    brick = BrickSize(dims[0], dims[1], dims[2], mass)
    if brick.width > brick.length:
        raise PlanError(f"{source}: brick width {brick.width} m is larger than its length {brick.length} m")
    joint = _number(data["mortar_joint"], f"{source}: mortar_joint", positive=False)
    layers = input_checks.integer(data.get("layers", 2), f"{source}: layers", PlanError, 1, MAX_LAYERS)
    supply = None
    if data.get("supply") is not None:
        supply = _points([data["supply"]], f"{source}: supply")[0]
    if not isinstance(data["walls"], list) or not data["walls"]:
        raise PlanError(f"{source}: walls: expected a non-empty list of walls")
    if len(data["walls"]) > MAX_POINTS:
        raise PlanError(f"{source}: walls: {len(data['walls'])} walls, more than the {MAX_POINTS} a plan may hold")
    walls = []
    for w, wd in enumerate(data["walls"]):
        where = f"{source}: wall {w}"
        wd = _mapping(wd, _WALL_KEYS, where, ("points",))
        closed = input_checks.boolean(wd.get("closed", False), f"{where}: closed", PlanError)
        pts = _points(wd["points"], f"{where}: points")
        if len(pts) < (3 if closed else 2):
            raise PlanError(
                f"{where}: a {'closed' if closed else 'open'} wall needs at least {3 if closed else 2} points"
            )
        pts = _merge_collinear(pts, closed, where)
        openings_data = wd.get("openings") or []
        if not isinstance(openings_data, list):
            raise PlanError(f"{where}: openings: expected a list of {{start, width}}")
        openings = []
        for k, od in enumerate(openings_data):
            od = _mapping(od, _OPENING_KEYS, f"{where} opening {k}", ("start", "width"))
            openings.append(
                Opening(
                    _number(od["start"], f"{where} opening {k}: start", positive=False, hi=1e5),
                    _number(od["width"], f"{where} opening {k}: width", hi=1e5),
                )
            )
        name = input_checks.string(wd.get("name", f"wall {w}"), f"{where}: name", PlanError)
        walls.append(Wall(pts, closed, tuple(sorted(openings, key=lambda o: o.start)), name))
    if sum(len(w.points) for w in walls) > MAX_POINTS:
        raise PlanError(f"{source}: walls: more than the {MAX_POINTS} points a plan may hold")
    name = input_checks.string(data.get("name", source), f"{source}: name", PlanError)
    build = checked_build_settings(data.get("build"), f"{source}: build")
    return BuildingPlan(brick, joint, tuple(walls), layers, supply, name, build)


def load_plan(path: str) -> BuildingPlan:
    """Reads a plan YAML file (see the module docstring for the schema)."""
    data = input_checks.load_yaml(path, PlanError)
    return plan_from_dict(data, path, os.path.dirname(os.path.abspath(path)))


# ---------------------------------------------------------------- geometry
def _xy(p: np.ndarray) -> str:
    return f"({p[0]:.4f}, {p[1]:.4f}) m"


def _cross(u: np.ndarray, v: np.ndarray) -> float:
    return float(u[0] * v[1] - u[1] * v[0])


def point_on_segment(p: np.ndarray, seg: Segment, tol: float = TOLERANCE) -> float | None:
    """Distance along ``seg`` of p if p lies on it (ends included), else None."""
    d = p - seg.p0
    s = float(d @ seg.direction)
    if -tol <= s <= seg.length + tol and abs(_cross(seg.direction, d)) <= tol:
        return s
    return None


def _contact(a: Segment, b: Segment) -> np.ndarray | None:
    """A point where two segments touch, or None; an overlap along a line is reported by its middle."""
    r, s = a.p1 - a.p0, b.p1 - b.p0
    denom = _cross(r, s)
    q = b.p0 - a.p0
    if abs(denom) < 1e-12:
        if abs(_cross(q, r)) > TOLERANCE * np.linalg.norm(r):
            return None  # parallel, apart
        t0, t1 = sorted(((b.p0 - a.p0) @ r / (r @ r), (b.p1 - a.p0) @ r / (r @ r)))
        lo, hi = max(t0, 0.0), min(t1, 1.0)
        if hi < lo - TOLERANCE / np.linalg.norm(r):
            return None
        return a.p0 + r * (lo + hi) / 2
    t, u = _cross(q, s) / denom, _cross(q, r) / denom
    eps_t, eps_u = TOLERANCE / np.linalg.norm(r), TOLERANCE / np.linalg.norm(s)
    if -eps_t <= t <= 1 + eps_t and -eps_u <= u <= 1 + eps_u:
        return a.p0 + t * r
    return None


def neighbours(segs: tuple[Segment, ...] | list[Segment], tol: float = TOLERANCE) -> list[np.ndarray]:
    """Per segment, the indices (ascending) of the other segments whose bounding boxes touch its own.

    A sweep over x-sorted boxes: O(n log n + pairs), so plans of tens of
    thousands of segments are checked in seconds, not compared pair by pair.
    """
    if not segs:
        return []
    p0 = np.array([s.p0 for s in segs])
    p1 = np.array([s.p1 for s in segs])
    lo, hi = np.minimum(p0, p1) - tol, np.maximum(p0, p1) + tol
    order = np.argsort(lo[:, 0], kind="stable")
    lo_sorted = lo[order, 0]
    out: list[list[int]] = [[] for _ in segs]
    for rank, i in enumerate(order):
        stop = int(np.searchsorted(lo_sorted, hi[i, 0], side="right"))
        js = order[rank + 1 : stop]
        js = js[(lo[js, 1] <= hi[i, 1]) & (hi[js, 1] >= lo[i, 1])]
        for j in js:
            out[i].append(int(j))
            out[int(j)].append(int(i))
    return [np.array(sorted(x), dtype=int) for x in out]


def _is_end(p: np.ndarray, seg: Segment) -> bool:
    return bool(min(np.linalg.norm(p - seg.p0), np.linalg.norm(p - seg.p1)) <= TOLERANCE)


def validate_geometry(plan: BuildingPlan) -> None:
    """Raises PlanError for a plan no bond can lay (robot-independent checks).

    Segments shorter than a brick, corners that are not right angles,
    crossings and overlaps, openings off a straight run or too near its ends.
    """
    brick = plan.brick
    if plan.mortar_joint >= brick.length / 2:
        raise PlanError(f"mortar_joint {plan.mortar_joint} m: must be well below half a brick ({brick.length / 2} m)")
    input_checks.integer(plan.layers, "layers", PlanError, 1, MAX_LAYERS)
    length = sum(seg.length for seg in plan.segments)
    bricks = length / plan.module * plan.layers
    if bricks > MAX_BRICKS:
        raise PlanError(
            f"the plan needs about {bricks:.3g} bricks ({length:.4g} m of wall in {plan.layers} layers), "
            f"more than the {MAX_BRICKS} one build may lay"
        )
    segs = plan.segments
    for seg in segs:
        if seg.length < brick.length:
            raise PlanError(
                f"{seg.label} from {_xy(seg.p0)} to {_xy(seg.p1)} is {seg.length:.4f} m long, "
                f"shorter than a brick ({brick.length} m)"
            )
    near = neighbours(segs)
    for i, a in enumerate(segs):
        for b in (segs[j] for j in near[i] if j > i):
            p = _contact(a, b)
            if p is None:
                continue
            end_a, end_b = _is_end(p, a), _is_end(p, b)
            parallel = abs(_cross(a.direction, b.direction)) < 1e-9
            who = f"wall {a.wall}" + (" crosses itself" if a.wall == b.wall else f" and wall {b.wall} cross")
            if parallel:
                other_a = a.p1 if np.linalg.norm(p - a.p0) <= TOLERANCE else a.p0
                other_b = b.p1 if np.linalg.norm(p - b.p0) <= TOLERANCE else b.p0
                end_to_end = end_a and end_b and (other_a - p) @ (other_b - p) < 0
                if end_to_end and a.wall != b.wall:
                    raise PlanError(
                        f"walls {a.wall} and {b.wall} meet in a straight line at {_xy(p)}: make them one wall"
                    )
                raise PlanError(f"{who} (along a line) at {_xy(p)}")
            if not (end_a or end_b):
                raise PlanError(f"{who} at {_xy(p)}: walls may meet only at corners and T junctions")
            if abs(a.direction @ b.direction) > 1e-6:
                angle = np.degrees(np.arccos(np.clip(abs(a.direction @ b.direction), 0, 1)))
                raise PlanError(
                    f"{a.label} and {b.label} meet at {angle:.1f} deg at {_xy(p)}: "
                    "bricks bond only at right-angle corners and T junctions"
                )
    _check_junction_degree(plan)
    _check_openings(plan)


def _check_junction_degree(plan: BuildingPlan) -> None:
    """At most two segment ends may meet at a point (an L); a T is an end on another segment's side."""

    ends = [(s, s.p0) for s in plan.segments] + [(s, s.p1) for s in plan.segments]
    points = np.array([p for _, p in ends])
    tree = cKDTree(points)
    counts = tree.query_ball_point(points, TOLERANCE, return_length=True)
    crowded = np.flatnonzero(counts > 2)
    if crowded.size:
        p = points[crowded[0]]
        meeting = [ends[m][0] for m in tree.query_ball_point(p, TOLERANCE)]
        raise PlanError(
            f"{len(meeting)} wall ends meet at {_xy(p)} ({', '.join(t.label for t in meeting)}): "
            "let one wall run through the junction"
        )


def _check_openings(plan: BuildingPlan) -> None:
    margin = plan.brick.length
    by_wall: dict[int, list[Segment]] = {}
    for seg in plan.segments:
        by_wall.setdefault(seg.wall, []).append(seg)
    for wi, wall in enumerate(plan.walls):
        segs = by_wall.get(wi, [])
        last_end = -np.inf
        for k, op in enumerate(wall.openings):
            where = f"wall {wi} opening {k} (start {op.start} m, width {op.width} m)"
            if op.start < last_end:
                raise PlanError(f"{where}: overlaps the opening before it")
            last_end = op.start + op.width
            host = [s for s in segs if s.start - TOLERANCE <= op.start and last_end <= s.start + s.length + TOLERANCE]
            if not host:
                raise PlanError(
                    f"{where}: must lie within one straight run of the wall (wall length {wall.length:.4f} m)"
                )
            seg = host[0]
            a, b = op.start - seg.start, last_end - seg.start
            if a < margin or b > seg.length - margin:
                raise PlanError(
                    f"{where}: must keep a brick length ({margin} m) of wall from the ends of {seg.label} "
                    f"(0 .. {seg.length:.4f} m along it)"
                )
