"""Faults to inject into a simulation, and the rules that detect them (no Diagram here).

Fault kinds (each on one cable i, from time t on):
  * ``cable_break``: the cable's tension drops to zero;
  * ``winch_saturation``: the winch delivers at most ``value`` N m (an overheating motor, say);
  * ``encoder_slip``: the encoder reading jumps by ``value`` rad and stays off;
  * ``encoder_noise``: the reading gets Gaussian noise of ``value`` rad standard deviation.

Detection uses what a real controller has: the torque it commands, the
feed-forward it planned, and the encoder readings. See
:class:`cdpr_drake.systems.FaultMonitor` for the rules and their thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import FaultError

KINDS = ("cable_break", "winch_saturation", "encoder_slip", "encoder_noise")

VALUE_RANGES: dict[str, tuple[float, float, str]] = {
    "cable_break": (0.0, 0.0, ""),
    "winch_saturation": (0.0, 1e6, "N m"),  # the torque the winch can still give
    "encoder_slip": (-1e4, 1e4, "rad"),
    "encoder_noise": (0.0, 100.0, "rad"),
}
"""The range of each kind's ``value``: finite, and 0 for a break (it has none)."""


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` on cable ``cable`` from ``time`` (s); ``value`` as the kind needs (SI)."""

    kind: str
    cable: int
    time: float
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise FaultError(f"fault kind {self.kind!r} unknown; choose one of {', '.join(KINDS)}")
        input_checks.integer(self.cable, f"fault {self.kind}: cable", FaultError, 0, 10_000)
        input_checks.number(self.time, f"fault {self.kind}: time", FaultError, 0.0, 1e6, "s")
        lo, hi, unit = VALUE_RANGES[self.kind]
        value = input_checks.number(self.value, f"fault {self.kind}: value", FaultError, lo, hi, unit)
        if self.kind != "cable_break" and value == 0:
            raise FaultError(f"fault {self.kind}: value 0 {unit} is no fault; give its size")


@dataclass(frozen=True)
class FaultSchedule:
    """The faults of one run."""

    faults: tuple[Fault, ...] = field(default_factory=tuple)

    def check(self, n_cables: int, t_end: float | None = None) -> None:
        """Raises FaultError for a fault on a cable the robot lacks, or (given ``t_end``) after the run ends."""
        for f in self.faults:
            if not 0 <= f.cable < n_cables:
                raise FaultError(f"fault {f.kind}: cable {f.cable} does not exist (the robot has {n_cables})")
            if t_end is not None and f.time >= t_end:
                raise FaultError(
                    f"fault {f.kind} at {f.time:g} s: the run ends at {t_end:g} s, so it could never happen"
                )

    def times(self, kind: str, n: int) -> np.ndarray:
        """(n,) the time each cable's fault of ``kind`` starts (inf: never)."""
        out = np.full(n, np.inf)
        for f in self.faults:
            if f.kind == kind:
                out[f.cable] = min(out[f.cable], f.time)
        return out

    def values(self, kind: str, n: int, default: float) -> np.ndarray:
        out = np.full(n, default)
        for f in self.faults:
            if f.kind == kind:
                out[f.cable] = f.value
        return out
