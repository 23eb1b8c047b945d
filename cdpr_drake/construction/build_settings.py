"""How the robot builds: the build's settings (tool, speeds, accelerations, waits, the timing's margin), by
brick size, and the checks of a plan's ``build:`` section and of the command line's build flags."""

from __future__ import annotations

from dataclasses import dataclass, fields

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import PlanError


@dataclass(frozen=True)
class BuildSettings:
    """How the robot builds (SI units)."""

    tool_length: float = 0.070  # platform bottom face to the gripper's jaws (a held brick's top)
    feeder_height: float = 0.040  # the feeder table's top, where it presents bricks (m above the floor)
    clearance: float = 0.015  # carried brick's bottom above the course being laid, while travelling
    approach_height: float = 0.010  # the last part of a descent, taken slowly
    speed: float = 0.30  # peak speed of a move (m/s)
    acceleration: float = 1.5  # peak acceleration of a move (m/s^2)
    approach_speed: float = 0.05  # peak speed of the last approach_height of a descent (m/s)
    bead_speed: float = 0.04  # peak speed along a mortar bead (m/s)
    grip_time: float = 0.3  # s at the supply before lifting
    settle_time: float = 0.4  # s at the target before releasing
    release_time: float = 0.2  # s after releasing before retreating
    min_move_time: float = 0.2  # s
    winch_speed: float | None = 0.5  # the winches' cable speed limit (m/s), timed to and checked; None: neither
    winch_acceleration: float | None = 5.0  # their cable acceleration limit (m/s^2); None: neither
    tension_margin: float = 1.0  # N: the optimal timing keeps every tension within [f_min + it, f_max - it]
    timing_smoothing: float = 0.05  # s: the optimal timing's moving average (continuous accelerations)
    cable_radius: float = 0.0005  # m: the cable's radius with a margin, for the cable-brick clearance
    check_rate_hz: float = 100.0  # how often the check samples the build's moves (Hz)


FULL_SIZE_SETTINGS = BuildSettings(
    tool_length=0.35,
    feeder_height=0.80,
    clearance=0.05,
    approach_height=0.03,
    speed=2.0,
    acceleration=2.0,
    approach_speed=0.10,
    bead_speed=0.25,
    grip_time=0.8,
    settle_time=0.8,
    release_time=0.4,
    min_move_time=0.5,
    winch_speed=2.0,
    winch_acceleration=3.0,
    tension_margin=80.0,
    timing_smoothing=0.05,
    cable_radius=0.004,
    check_rate_hz=20.0,
)
"""How the building robot builds with full-size bricks: a 0.35 m tool, a feeder table at 0.8 m,
every move timed optimally within the winches' 2 m/s and 3 m/s^2 of cable and an 80 N tension margin
(by hand: quintic at 2 m/s and 2 m/s^2), 0.8 s to grip and to settle (docs/construction.md)."""

FULL_SIZE_BRICK = 0.10
"""A plan whose brick is at least this long (m) is built with :data:`FULL_SIZE_SETTINGS`."""


BUILD_RANGES: dict[str, tuple[float, float, str, bool]] = {
    "tool_length": (0.0, 10.0, "m", True),
    "feeder_height": (0.0, 100.0, "m", False),
    "clearance": (0.0, 10.0, "m", False),
    "approach_height": (0.0, 10.0, "m", False),
    "speed": (0.0, 100.0, "m/s", True),
    "acceleration": (0.0, 1000.0, "m/s^2", True),
    "approach_speed": (0.0, 100.0, "m/s", True),
    "bead_speed": (0.0, 100.0, "m/s", True),
    "grip_time": (0.0, 3600.0, "s", False),
    "settle_time": (0.0, 3600.0, "s", False),
    "release_time": (0.0, 3600.0, "s", False),
    "min_move_time": (0.0, 3600.0, "s", True),
    "winch_speed": (0.0, 100.0, "m/s", True),
    "winch_acceleration": (0.0, 1000.0, "m/s^2", True),
    "tension_margin": (0.0, 1e6, "N", False),
    "timing_smoothing": (0.0, 10.0, "s", False),
    "cable_radius": (0.0, 1.0, "m", False),
    "check_rate_hz": (0.0, 1e4, "Hz", True),
}
"""Each build setting's range [lo, hi] (lo excluded where the flag says so) and unit: beyond it a value is
a typo. ``winch_speed`` and ``winch_acceleration`` may also be null (no limit, neither timed to nor
checked)."""

NULLABLE = ("winch_speed", "winch_acceleration")
"""The build settings that may be null."""


def checked_build_settings(data: object, where: str) -> tuple[tuple[str, float | None], ...]:
    """A plan's ``build:`` mapping (or the command line's flags) checked: known keys (an unknown one named
    with the nearest), numbers within :data:`BUILD_RANGES`; returned as ((name, value), ...) in the
    settings' order, to lay over the brick size's defaults (:func:`cdpr_drake.construction.sequence.settings_for`)."""
    if data is None:
        return ()
    data = input_checks.mapping(data, where, PlanError, set(BUILD_RANGES))
    out: list[tuple[str, float | None]] = []
    for f in fields(BuildSettings):
        if f.name not in data:
            continue
        value = data[f.name]
        if value is None and f.name in NULLABLE:
            out.append((f.name, None))
            continue
        lo, hi, unit, lo_open = BUILD_RANGES[f.name]
        out.append((f.name, input_checks.number(value, f"{where}: {f.name}", PlanError, lo, hi, unit, lo_open=lo_open)))
    return tuple(out)


__all__ = [
    "BUILD_RANGES",
    "FULL_SIZE_BRICK",
    "FULL_SIZE_SETTINGS",
    "NULLABLE",
    "BuildSettings",
    "checked_build_settings",
]
