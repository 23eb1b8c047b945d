"""Walls and doors from a DXF drawing (read with ezdxf, the optional ``dxf`` extra).

A plan YAML names the drawing instead of (or besides) listing walls::

    dxf: {file: house.dxf, wall_layer: WALLS, door_layer: DOORS, units: mm}

Walls are the LWPOLYLINE, POLYLINE and LINE entities on ``wall_layer``
(every layer when it is omitted, except ``door_layer``): their centre lines,
closed when the polyline is. Doors are LINE entities on ``door_layer`` drawn
along a wall's centre line: each becomes an opening of its length on that
wall. Coordinates are scaled to metres by ``units`` (mm, cm, m, in) or, when
``units`` is omitted, by the drawing's $INSUNITS header.
"""

from __future__ import annotations

import logging
import os

import numpy as np

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import PlanError

MAX_DXF_BYTES = 64 * 2**20
"""The largest drawing read (bytes)."""
MAX_POINTS = 100_000
"""The most wall vertices (or wall entities) a drawing may hold."""

UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "in": 0.0254}
_INSUNITS = {1: 0.0254, 4: 1e-3, 5: 1e-2, 6: 1.0}  # DXF $INSUNITS codes: inch, mm, cm, m
_KEYS = {"file", "wall_layer", "door_layer", "units"}


def _scale(doc, units, where: str) -> float:
    if units is not None:
        return UNITS[input_checks.choice(units, f"{where}: units", PlanError, tuple(UNITS))]
    code = doc.header.get("$INSUNITS", 0)
    if not isinstance(code, int) or code not in _INSUNITS:
        raise PlanError(
            f"{where}: the drawing does not say its units ($INSUNITS = {code}); give units: mm, cm, m or in"
        )
    return _INSUNITS[code]


_NUMERIC_CODES = (
    (10, 99), (110, 179), (210, 239), (270, 299), (370, 389), (400, 409), (420, 429), (440, 459), (1010, 1071)
)  # fmt: skip
"""The DXF group codes whose values are numbers (coordinates, integers, flags)."""


def _check_ascii_numbers(data: bytes, where: str) -> None:
    """Refuses group codes and numeric values written in other than ASCII digits.

    ezdxf reads numbers with Python's int() and float(), which take "１０" and
    Arabic-Indic digits; every other loader here refuses them, and so does this one.
    """
    if data.isascii():
        return
    lines = data.decode("utf-8", errors="replace").splitlines()
    for i in range(0, len(lines) - 1, 2):
        code = lines[i].strip()
        if not code.isascii():
            raise PlanError(f"{where}: line {i + 1}: group code {input_checks.short(code)} is not in ASCII digits")
        if code.isdigit() and any(lo <= int(code) <= hi for lo, hi in _NUMERIC_CODES) and not lines[i + 1].isascii():
            raise PlanError(
                f"{where}: line {i + 2}: {input_checks.short(lines[i + 1].strip())} is not a number in ASCII digits"
            )


def walls_from_dxf(spec: dict, base_dir: str = ".", where: str = "dxf") -> list[dict]:
    """The walls (as plan-schema mappings, metres) of the drawing that ``spec`` names."""
    input_checks.mapping(spec, where, PlanError, _KEYS, ("file",))
    try:
        import ezdxf
    except ImportError:
        raise PlanError(f"{where}: reading DXF needs ezdxf: pip install 'cdpr-drake[dxf]'") from None
    path = os.path.join(base_dir, input_checks.string(spec["file"], f"{where}: file", PlanError, 4096))
    data = input_checks.read_bytes(path, PlanError, MAX_DXF_BYTES)  # missing, unreadable or oversized: one clear line
    _check_ascii_numbers(data, f"{where}: {path}")
    logging.getLogger("ezdxf").setLevel(logging.ERROR)  # its notes on a broken file precede our one error line
    try:
        doc = ezdxf.readfile(path)
    except OSError:
        raise PlanError(f"{where}: {path}: cannot be read") from None
    except Exception as error:  # noqa: BLE001 - ezdxf raises many kinds (DXFError, ValueError, IndexError ...)
        raise PlanError(f"{where}: {path}: is not a valid DXF file ({type(error).__name__})") from None
    scale = _scale(doc, spec.get("units"), where)
    wall_layer = spec.get("wall_layer")
    door_layer = input_checks.string(spec.get("door_layer", "DOORS"), f"{where}: door_layer", PlanError)
    if wall_layer is not None:
        wall_layer = input_checks.string(wall_layer, f"{where}: wall_layer", PlanError)
    try:
        walls, doors = _entities(doc, scale, wall_layer, door_layer)
    except PlanError as error:
        raise PlanError(f"{where}: {path}: {error}") from None
    except Exception as error:  # noqa: BLE001 - a malformed entity fails inside ezdxf when read
        raise PlanError(f"{where}: {path}: a malformed entity ({type(error).__name__})") from None
    if not walls:
        raise PlanError(f"{where}: {path}: no LWPOLYLINE, POLYLINE or LINE on layer {wall_layer or '(any)'}")
    limit = input_checks.MAX_COORDINATE
    for wall in walls:
        input_checks.array(wall["points"], f"{where}: {path}: {wall['name']}", PlanError, (None, 2), -limit, limit, "m")
        if len(wall["points"]) > MAX_POINTS:
            raise PlanError(f"{where}: {path}: {wall['name']} has more than the {MAX_POINTS} points a plan may hold")
    for k, door in enumerate(doors):
        input_checks.array(door, f"{where}: door {k}", PlanError, (2, 2), -limit, limit, "m")
        _add_door(walls, door, f"{where}: door {k} (layer {door_layer})")
    return walls


def _entities(doc, scale: float, wall_layer: str | None, door_layer: str) -> tuple[list[dict], list[np.ndarray]]:
    """The wall polylines (plan-schema mappings, m) and door lines ((2, 2), m) of a drawing's model space."""
    from ezdxf.entities import Line, LWPolyline, Polyline

    walls: list[dict] = []
    doors: list[np.ndarray] = []
    for e in doc.modelspace():
        layer, kind = e.dxf.layer, e.dxftype()
        if layer == door_layer:
            if isinstance(e, Line):
                doors.append(scale * np.array([[e.dxf.start[0], e.dxf.start[1]], [e.dxf.end[0], e.dxf.end[1]]]))
            continue
        if wall_layer is not None and layer != wall_layer:
            continue
        if isinstance(e, LWPolyline):
            pts, closed = [tuple(p) for p in e.get_points("xy")], bool(e.closed)
        elif isinstance(e, Polyline):
            pts, closed = [(v.dxf.location[0], v.dxf.location[1]) for v in e.vertices], bool(e.is_closed)
        elif isinstance(e, Line):
            pts, closed = [(e.dxf.start[0], e.dxf.start[1]), (e.dxf.end[0], e.dxf.end[1])], False
        else:
            continue
        with np.errstate(over="ignore", invalid="ignore"):
            points = scale * np.array(pts, float)
        walls.append({"points": points.tolist(), "closed": closed, "name": f"{kind} {len(walls)}"})
        if len(walls) > MAX_POINTS:
            raise PlanError(f"more than {MAX_POINTS} wall entities; not a plan this program builds")
    return walls, doors


def _add_door(walls: list[dict], door: np.ndarray, where: str) -> None:
    """Adds the opening a door line marks to the wall whose centre line it lies on."""
    for wall in walls:
        pts = np.array(wall["points"])
        if wall["closed"]:
            pts = np.vstack([pts, pts[:1]])
        start = 0.0
        for p0, p1 in zip(pts[:-1], pts[1:], strict=True):
            d = p1 - p0
            length = float(np.linalg.norm(d))
            if length < 1e-12:
                continue  # a repeated point: the plan's own check names it
            u = d / length
            s = (door - p0) @ u
            off = np.abs((door - p0) @ np.array([-u[1], u[0]]))
            if np.all(off < 1e-6) and np.all(s >= -1e-9) and np.all(s <= length + 1e-9):
                wall.setdefault("openings", []).append({"start": start + float(s.min()), "width": float(np.ptp(s))})
                return
            start += length
    raise PlanError(f"{where}: from {door[0].round(4).tolist()} to {door[1].round(4).tolist()} m lies on no wall")
