"""Courses of bricks along a plan's walls, in stretcher bond.

Every wall segment carries one brick-wide course per layer, the bricks
centred on its centre line. The bond:
  * head joints follow a grid of period M = L + j (brick length plus joint)
    along the segment; odd layers shift it by M / 2, so every head joint sits
    over the middle of a brick below (the stagger);
  * at an L corner one segment runs through to the outer face (+w/2 past the
    corner point) and the other butts against it (stops w/2 + j short): in
    even layers the segment nearer W's x axis runs through; the roles swap
    every layer, so the corners interlock;
  * at a T junction the through wall runs on in even layers with the stem
    butting against it; in odd layers the stem runs into the through wall to
    its far face and the through wall stops either side of it;
  * openings are gaps in every layer;
  * where a run does not fit whole bricks, bricks are cut: the grid's phase
    along each segment is chosen to make the shortest cut as long as
    possible (no cut shorter than a quarter brick is accepted).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cdpr_drake.common.errors import PlanError
from cdpr_drake.construction.plan import TOLERANCE, BuildingPlan, Segment, neighbours, point_on_segment

MIN_CUT_FRACTION = 0.25  # shortest cut brick, as a fraction of a full brick


@dataclass(frozen=True)
class Brick:
    """One brick of the layout: where it goes (its centre p_WBo (3,), m) and its yaw (rad).

    The brick frame B has x along the wall (the brick's length), z up; ``yaw``
    is the angle of B's x from W's x, in (-pi/2, pi/2] (a brick is the same
    turned half a turn). ``length`` is below the full brick's for a cut brick.
    """

    layer: int
    index: int  # laying order within the layer
    wall: int
    segment: int
    center: np.ndarray
    yaw: float
    length: float
    width: float
    height: float

    def footprint(self) -> np.ndarray:
        """The 4 corners (4, 2) of the brick's footprint in W's floor plane (m)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        ux, uy = np.array([c, s]), np.array([-s, c])
        hl, hw = self.length / 2, self.width / 2
        signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]])
        return self.center[:2] + signs[:, :1] * hl * ux + signs[:, 1:] * hw * uy

    @property
    def top(self) -> float:
        return float(self.center[2] + self.height / 2)

    @property
    def bottom(self) -> float:
        return float(self.center[2] - self.height / 2)


@dataclass(frozen=True)
class Run:
    """A continuous piece of one course along a segment: from ``a`` to ``b`` (m along it)."""

    segment: Segment
    a: float
    b: float

    @property
    def p_start(self) -> np.ndarray:
        return self.segment.p0 + self.a * self.segment.direction

    @property
    def p_end(self) -> np.ndarray:
        return self.segment.p0 + self.b * self.segment.direction

    @property
    def length(self) -> float:
        return self.b - self.a


@dataclass(frozen=True)
class Course:
    """One layer of bricks (in laying order) and the runs they fill."""

    layer: int
    bricks: list[Brick]
    runs: list[Run] = field(default_factory=list)
    z_bottom: float = 0.0  # m: the course's bed (floor or top of the bed joint)


# ------------------------------------------------------------- junctions
@dataclass
class _Ends:
    """For one segment: what is at each end, and the T junctions along it."""

    kind: list[str]  # per end (0: p0, 1: p1): "free", "corner", "stem"
    partner: list[int]  # the other segment at a corner, or the through segment of a stem
    tees: list[float]  # distances along this segment of stems ending on its side


def _junctions(plan: BuildingPlan) -> list[_Ends]:
    segs = plan.segments
    out = [_Ends(["free", "free"], [-1, -1], []) for _ in segs]
    near = neighbours(segs)
    for i, s in enumerate(segs):
        for e, p in enumerate((s.p0, s.p1)):
            for j in near[i].tolist():
                t = segs[j]
                if min(np.linalg.norm(p - t.p0), np.linalg.norm(p - t.p1)) <= TOLERANCE:
                    out[i].kind[e], out[i].partner[e] = "corner", j
                    break
                d = point_on_segment(p, t)
                if d is not None:
                    out[i].kind[e], out[i].partner[e] = "stem", j
                    out[j].tees.append(d)
                    break
    return out


def _leads(segs: tuple[Segment, ...], i: int, other: int) -> bool:
    """Whether segment i runs through its corner with ``other`` in even layers: the one nearer W's x axis does."""
    ui, uo = abs(segs[i].direction[0]), abs(segs[other].direction[0])
    return ui > uo + 1e-9 or (abs(ui - uo) <= 1e-9 and i < other)


def _extents(
    plan: BuildingPlan, ends: list[_Ends], i: int, parity: int
) -> tuple[tuple[float, float], list[tuple[float, float]]]:
    """The course's extent [a, b] along segment i for a layer parity, and its gaps [(g0, g1)]."""
    seg = plan.segments[i]
    w, j = plan.brick.width, plan.mortar_joint
    through, butt = w / 2, -(w / 2 + j)
    ext = []
    for e in (0, 1):
        kind, other = ends[i].kind[e], ends[i].partner[e]
        if kind == "free":
            ext.append(0.0)
        elif kind == "corner":
            runs_through = _leads(plan.segments, i, other) == (parity == 0)
            ext.append(through if runs_through else butt)
        else:  # a stem: butts in even layers, runs into the through wall in odd ones
            ext.append(butt if parity == 0 else through)
    gaps = []
    for op in plan.walls[seg.wall].openings:
        g0 = op.start - seg.start
        if -TOLERANCE <= g0 <= seg.length + TOLERANCE:
            gaps.append((g0, g0 + op.width))
    if parity == 1:
        gaps += [(d - w / 2 - j, d + w / 2 + j) for d in ends[i].tees]
    return (-ext[0], seg.length + ext[1]), sorted(gaps)


def _junction_points(plan: BuildingPlan, ends: list[_Ends], i: int, parity: int) -> list[float]:
    """Where (m along segment i) runs of this parity end against another wall: corners and T junctions."""
    (a, b), _ = _extents(plan, ends, i, parity)
    w, j = plan.brick.width, plan.mortar_joint
    points = [x for x, e in ((a, 0), (b, 1)) if ends[i].kind[e] != "free"]
    if parity == 1:
        points += [d + s * (w / 2 + j) for d in ends[i].tees for s in (-1, 1)]
    return points


def _runs(extent: tuple[float, float], gaps: list[tuple[float, float]]) -> list[tuple[float, float]]:
    pieces = [extent]
    for g0, g1 in gaps:
        nxt = []
        for a, b in pieces:
            if g1 <= a or g0 >= b:
                nxt.append((a, b))
                continue
            if g0 > a:
                nxt.append((a, g0))
            if g1 < b:
                nxt.append((g1, b))
        pieces = nxt
    return pieces


def _fill(a: float, b: float, phase: float, module: float, joint: float) -> list[tuple[float, float]]:
    """Bricks [(s0, s1)] filling [a, b] with head joints centred on phase + k module.

    A joint that straddles an end of the run shortens the brick next to it
    (the end joint grows by less than half a joint) rather than leaving a
    sliver; no brick is longer than module - joint.
    """
    k0 = np.ceil((a - joint / 2 - phase) / module)
    joints = phase + module * np.arange(k0, np.floor((b + joint / 2 - phase) / module) + 1)
    joints = joints[(joints > a - joint / 2) & (joints < b + joint / 2)]
    starts = np.r_[a, joints + joint / 2]
    ends = np.r_[joints - joint / 2, b]
    starts, ends = np.maximum(starts, a), np.minimum(ends, b)
    keep = ends - starts > TOLERANCE
    return list(zip(starts[keep].tolist(), ends[keep].tolist(), strict=True))


def _best_phase(
    plan: BuildingPlan,
    runs: dict[int, list[tuple[float, float]]],
    classic: float,
    junctions: dict[int, list[float]],
) -> tuple[float, float]:
    """The grid phase for one segment's runs (per parity): masons' preferences, in order.

    No cut shorter than a quarter brick; then the fewest cut bricks against a
    corner or T junction (cuts belong at openings and free ends); then the
    fewest cuts; then the phase nearest the classic one (a whole brick at the
    corner that runs through). Returns (phase, shortest brick length); if no
    phase avoids short cuts, the one with the longest shortest brick.
    """
    module, joint, L = plan.module, plan.mortar_joint, plan.brick.length
    min_cut = MIN_CUT_FRACTION * L
    best: tuple = (False, -np.inf, -np.inf, -np.inf)
    best_phase, best_shortest = classic % module, -np.inf
    for phase in np.r_[classic, classic + np.arange(1, 96) * module / 96] % module:
        bricks = [
            (s0, s1, parity)
            for parity, pieces in runs.items()
            for a, b in pieces
            for s0, s1 in _fill(a, b, phase + parity * module / 2, module, joint)
        ]
        lengths = np.array([s1 - s0 for s0, s1, _ in bricks])
        shortest = float(lengths.min())
        acceptable = shortest >= min_cut - 1e-9
        cut = lengths < L - 1e-9
        at_junction = sum(
            1
            for (s0, s1, parity), c in zip(bricks, cut, strict=True)
            if c and any(min(abs(s0 - x), abs(s1 - x)) < 1e-7 for x in junctions[parity])
        )
        offset = abs((phase - classic + module / 2) % module - module / 2)
        key = (acceptable, -at_junction if acceptable else shortest, -int(cut.sum()), -offset)
        if key > best:
            best, best_phase, best_shortest = key, float(phase), shortest
    return best_phase, best_shortest


def lay_bricks(plan: BuildingPlan, layers: int | None = None) -> list[Course]:
    """The courses of ``plan`` (``layers`` of them, default the plan's), bricks in laying order.

    Raises PlanError naming the segment when a run cannot be filled without
    a brick shorter than a quarter brick, when a wall ends in another's
    opening, when bricks would overlap (two T junctions face to face, say)
    or when a brick would not rest on the course below.
    """
    layers = plan.layers if layers is None else int(layers)
    if layers < 1:
        raise PlanError(f"layers: expected at least 1, got {layers}")
    brick, joint = plan.brick, plan.mortar_joint
    ends = _junctions(plan)
    segs = plan.segments
    _check_stems_clear_of_openings(plan, ends)
    parities = (0, 1) if layers > 1 else (0,)
    pieces: dict[int, dict[int, list[tuple[float, float]]]] = {}
    phases: dict[int, float] = {}
    for i, seg in enumerate(segs):
        pieces[i] = {p: _runs(*_extents(plan, ends, i, p)) for p in parities}
        for p in parities:
            for a, b in pieces[i][p]:
                if b - a < MIN_CUT_FRACTION * brick.length:
                    raise PlanError(
                        f"{seg.label}: a run of {max(b - a, 0.0):.4f} m (between {a:.4f} and {b:.4f} m along it) "
                        f"is shorter than a quarter brick; move the opening or the junction"
                    )
        # Classic: a full brick at the start of the layer whose start runs through (or of layer 0).
        p_first = next((p for p in parities if _extents(plan, ends, i, p)[0][0] < 0), 0)
        start = pieces[i][p_first][0][0]
        classic = start + brick.length + joint / 2 - p_first * plan.module / 2
        junctions = {p: _junction_points(plan, ends, i, p) for p in parities}
        phases[i], shortest = _best_phase(plan, pieces[i], classic, junctions)
        if shortest < MIN_CUT_FRACTION * brick.length - 1e-9:
            raise PlanError(
                f"{seg.label}: its length {seg.length:.4f} m and openings leave a cut brick of {shortest:.4f} m "
                f"in every bond; lengthen or shorten it by about {(plan.module / 2):.4f} m"
            )
    courses = []
    for layer in range(layers):
        parity = layer % 2
        z_bottom = layer * plan.course_height
        bricks: list[Brick] = []
        runs: list[Run] = []
        for i, seg in enumerate(segs):
            u = seg.direction
            yaw = float(np.arctan2(u[1], u[0]))
            yaw = yaw - np.pi if yaw > np.pi / 2 + 1e-12 else yaw + np.pi if yaw <= -np.pi / 2 + 1e-12 else yaw
            for a, b in pieces[i][parity]:
                runs.append(Run(seg, a, b))
                for s0, s1 in _fill(a, b, phases[i] + parity * plan.module / 2, plan.module, joint):
                    mid = seg.p0 + u * (s0 + s1) / 2
                    bricks.append(
                        Brick(
                            layer,
                            len(bricks),
                            seg.wall,
                            seg.index,
                            np.r_[mid, z_bottom + brick.height / 2],
                            yaw,
                            s1 - s0,
                            brick.width,
                            brick.height,
                        )
                    )
        courses.append(Course(layer, bricks, runs, z_bottom))
        loose = unsupported(bricks, courses[-2].bricks, joint) if layer else []
        if loose:
            bad = bricks[loose[0]]
            raise PlanError(
                f"layer {layer + 1}: a brick of wall {bad.wall} segment {bad.segment} at ({bad.center[0]:.4f}, "
                f"{bad.center[1]:.4f}) m would not rest on the course below: an opening too near a junction"
            )
        clash = overlapping_pairs(bricks)
        if clash:
            one, two = bricks[clash[0][0]], bricks[clash[0][1]]
            raise PlanError(
                f"layer {layer}: bricks of wall {one.wall} segment {one.segment} and wall {two.wall} segment "
                f"{two.segment} overlap near ({one.center[0]:.4f}, {one.center[1]:.4f}) m: junctions too close together"
            )
    return courses


def _check_stems_clear_of_openings(plan: BuildingPlan, ends: list[_Ends]) -> None:
    """A wall may not end in, or within w/2 + j + L/4 of, an opening of the wall it meets."""
    for i, e in enumerate(ends):
        for k in (0, 1):
            if e.kind[k] != "stem":
                continue
            host = plan.segments[e.partner[k]]
            p = plan.segments[i].p0 if k == 0 else plan.segments[i].p1
            d = host.start + float((p - host.p0) @ host.direction)
            # The through wall's gap for the stem, and a quarter brick, must clear the opening.
            margin = plan.brick.width / 2 + plan.mortar_joint + MIN_CUT_FRACTION * plan.brick.length
            for n, op in enumerate(plan.walls[host.wall].openings):
                if op.start - margin < d < op.start + op.width + margin:
                    raise PlanError(
                        f"wall {plan.segments[i].wall} ends at ({p[0]:.4f}, {p[1]:.4f}) m less than {margin:.4f} m "
                        f"from wall {host.wall} opening {n} (start {op.start} m, width {op.width} m): move one of them"
                    )


# ----------------------------------------------------------------- checks
def _separated(P: np.ndarray, Q: np.ndarray, tol: float) -> bool:
    """Separating-axis test of two convex quadrilaterals (4, 2): True if a gap of at least -tol separates them."""
    for poly in (P, Q):
        for k in range(4):
            edge = poly[(k + 1) % 4] - poly[k]
            n = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            a, b = P @ n, Q @ n
            if a.max() <= b.min() + tol or b.max() <= a.min() + tol:
                return True
    return False


def overlapping_pairs(bricks: list[Brick], tol: float = 1e-7) -> list[tuple[int, int]]:
    """Index pairs of bricks (in one layer) whose footprints overlap by more than ``tol`` (m)."""
    out = []
    feet = [b.footprint() for b in bricks]
    centres = np.array([b.center[:2] for b in bricks]).reshape(-1, 2)
    radii = np.array([np.hypot(b.length, b.width) / 2 for b in bricks])
    for i in range(len(bricks)):
        near = np.flatnonzero(np.linalg.norm(centres[i + 1 :] - centres[i], axis=1) < radii[i + 1 :] + radii[i]) + i + 1
        out += [(i, int(k)) for k in near if not _separated(feet[i], feet[k], tol)]
    return out


def unsupported(upper: list[Brick], lower: list[Brick], joint: float, samples: int = 5) -> list[int]:
    """Indices of ``upper`` bricks not resting on ``lower`` (bricks and the mortar joints between them).

    A brick rests if every point of a ``samples`` x 3 grid on its footprint
    lies on a lower brick, each grown by a joint all round: the mortar fills
    the head joints and the butt joints at corners, which are one joint wide,
    or up to two where a run's end shortened the brick beside it.
    """
    out = []
    for k, b in enumerate(upper):
        c, s = np.cos(b.yaw), np.sin(b.yaw)
        u, v = np.array([c, s]), np.array([-s, c])
        su = np.linspace(-0.45, 0.45, samples) * b.length
        sv = np.linspace(-0.45, 0.45, 3) * b.width
        pts = b.center[:2] + su[:, None, None] * u + sv[None, :, None] * v
        pts = pts.reshape(-1, 2)
        covered = np.zeros(len(pts), bool)
        for d in lower:
            cd, sd = np.cos(d.yaw), np.sin(d.yaw)
            rel = pts - d.center[:2]
            x, y = rel @ np.array([cd, sd]), rel @ np.array([-sd, cd])
            covered |= (np.abs(x) <= d.length / 2 + joint + 1e-9) & (np.abs(y) <= d.width / 2 + joint + 1e-9)
        if not covered.all():
            out.append(k)
    return out


def head_joints(course: Course, segment: Segment, joint: float) -> np.ndarray:
    """Positions (m along ``segment``) of the head joints between neighbouring bricks of one course on it."""
    u = segment.direction
    on = [b for b in course.bricks if b.wall == segment.wall and b.segment == segment.index]
    spans = sorted(
        (float((b.center[:2] - segment.p0) @ u) - b.length / 2, float((b.center[:2] - segment.p0) @ u) + b.length / 2)
        for b in on
    )
    return np.array(
        [(e0 + s1) / 2 for (_, e0), (s1, _) in zip(spans[:-1], spans[1:], strict=True) if s1 - e0 <= joint + 1e-7]
    )
