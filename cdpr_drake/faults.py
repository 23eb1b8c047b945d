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

from cdpr_drake.errors import CdprError

KINDS = ("cable_break", "winch_saturation", "encoder_slip", "encoder_noise")


class FaultError(CdprError, ValueError):
    """A fault specification is invalid."""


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
        if not (np.isfinite(self.time) and self.time >= 0):
            raise FaultError(f"fault {self.kind}: time must be finite and >= 0, got {self.time}")
        if self.kind in ("winch_saturation", "encoder_noise") and not self.value > 0:
            raise FaultError(f"fault {self.kind}: value must be positive, got {self.value}")


@dataclass(frozen=True)
class FaultSchedule:
    """The faults of one run."""

    faults: tuple[Fault, ...] = field(default_factory=tuple)

    def check(self, n_cables: int) -> None:
        for f in self.faults:
            if not 0 <= f.cable < n_cables:
                raise FaultError(f"fault {f.kind}: cable {f.cable} does not exist (the robot has {n_cables})")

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
