"""How far a planned path overshoots its waypoints: a spline through waypoints ("through" mode) bulges
past them, which a plot of the path alone does not show.

The waypoints are found on the sampled path in order (each at the nearest sample after the previous
one); between two consecutive waypoints, the overshoot along x, y or z is how far the path leaves the
interval the two waypoints' coordinates span.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OVERSHOOT_TOLERANCE = 1e-3
"""An overshoot (m) up to this, or up to :data:`OVERSHOOT_FRACTION` of its segment's chord, is not warned of."""
OVERSHOOT_FRACTION = 0.05
"""The fraction of a segment's chord an overshoot may reach before it is warned of."""


@dataclass(frozen=True)
class Overshoot:
    """The path's worst overshoot of its waypoints.

    Attributes:
        sample_index: (K,) the sample at which each waypoint lies on the path.
        distance: the largest overshoot (m) over the segments and x, y, z.
        segment: the segment (between waypoints segment and segment + 1) where it is; -1 without one.
        axis: "x", "y" or "z".
        chord: that segment's straight length (m).
    """

    sample_index: np.ndarray
    distance: float
    segment: int
    axis: str
    chord: float

    @property
    def warned(self) -> bool:
        """The overshoot is beyond both :data:`OVERSHOOT_TOLERANCE` and :data:`OVERSHOOT_FRACTION` of its chord."""
        return self.distance > max(OVERSHOOT_TOLERANCE, OVERSHOOT_FRACTION * self.chord)

    def describe(self) -> str:
        return (
            f"the path overshoots its waypoints by {self.distance * 1e3:.1f} mm in {self.axis} between waypoints "
            f"{self.segment} and {self.segment + 1} ({self.chord * 1e3:.0f} mm apart): a spline through them bulges "
            "past them; stop at the waypoints (mode: stop) or add waypoints where it bulges"
        )


def waypoint_overshoot(positions: np.ndarray, waypoints: np.ndarray) -> Overshoot:
    """The overshoot of the sampled path ``positions`` (T, 3) past ``waypoints`` (K, 3) (m)."""
    positions = np.asarray(positions, float)
    waypoints = np.asarray(waypoints, float)
    index = []
    start = 0
    for w in waypoints:
        k = start + int(np.argmin(np.linalg.norm(positions[start:] - w, axis=1)))
        index.append(k)
        start = k
    worst = (0.0, -1, "x", 0.0)
    for s in range(len(index) - 1):
        a, b = waypoints[s], waypoints[s + 1]
        part = positions[index[s] : index[s + 1] + 1]
        if part.size == 0:
            continue
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        beyond = np.maximum(part - hi, lo - part).max(axis=0)
        axis = int(np.argmax(beyond))
        if beyond[axis] > worst[0]:
            worst = (float(beyond[axis]), s, "xyz"[axis], float(np.linalg.norm(b - a)))
    return Overshoot(np.array(index), *worst)


__all__ = ["OVERSHOOT_FRACTION", "OVERSHOOT_TOLERANCE", "Overshoot", "waypoint_overshoot"]
