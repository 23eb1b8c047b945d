"""Which motions a robot's cables resist at a pose: the Jacobian's conditioning, in words.

J (n, 6) maps the platform twist [v_WPo; w_WP] to the cable rates (paper eq. 2).
A twist t with J t = 0 changes no cable's length to first order: the cables
cannot resist it (no tension distribution balances a wrench that works along
it), and the design is singular there. To compare translations (m) with
rotations (rad), the angular columns are divided by the platform's half
diagonal rho (m), so that each column is dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr_drake.kinematics.loop_closure import jacobian
from cdpr_drake.kinematics.pose import PoseLike
from cdpr_drake.model.robot import CableRobot

SINGULAR_RTOL = 1e-6
"""sigma_min / sigma_max below this: a motion no cable resists (a million times less than the best)."""

NEARLY_SINGULAR_CONDITION = 100.0
"""A scaled condition number above this: a motion the cables barely resist (the presets: 3 to 27)."""

_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Conditioning:
    """The scaled Jacobian's singular values and the motions they leave unresisted.

    Attributes:
        singular_values: (6,) of J diag(1, 1, 1, 1/rho, 1/rho, 1/rho), largest first (dimensionless).
        condition_number: sigma_max / sigma_min (inf when singular).
        rank: how many singular values are above :data:`SINGULAR_RTOL` sigma_max.
        weakest: (k, 6) unit twists [v; rho w] the cables resist least: those of the zero singular
            values when singular, else the one of sigma_min.
        rho: the length (m) the angular columns were divided by.
    """

    singular_values: np.ndarray
    condition_number: float
    rank: int
    weakest: np.ndarray
    rho: float

    @property
    def singular(self) -> bool:
        return self.rank < 6

    @property
    def nearly_singular(self) -> bool:
        return not self.singular and self.condition_number > NEARLY_SINGULAR_CONDITION

    def verdict(self) -> str:
        """One line: singular (which motions no cable resists), nearly singular, or well conditioned."""
        motions = describe_motions(self.weakest)
        if self.singular:
            return (
                f"SINGULAR: the Jacobian has rank {self.rank} of 6; no cable resists {motions}: no tensions "
                "balance a force or torque along that, anywhere near this pose (spread the anchors apart)"
            )
        if self.nearly_singular:
            return (
                f"nearly singular (scaled condition number {self.condition_number:.3g} > "
                f"{NEARLY_SINGULAR_CONDITION:g}): the cables barely resist {motions}"
            )
        return f"well conditioned (scaled condition number {self.condition_number:.3g}); least resisted: {motions}"


def conditioning(robot: CableRobot, pose: PoseLike) -> Conditioning:
    """The :class:`Conditioning` of ``robot``'s Jacobian at ``pose`` (6,)."""
    size = robot.platform_box[1] - robot.platform_box[0]
    rho = max(float(np.linalg.norm(size)) / 2, 1e-3)
    scale = np.r_[1.0, 1.0, 1.0, 1.0 / rho, 1.0 / rho, 1.0 / rho]
    J = jacobian(robot, pose) * scale
    _, s, Vt = np.linalg.svd(J)
    s = np.r_[s, np.zeros(6 - s.size)] if s.size < 6 else s
    rank = int(np.sum(s > SINGULAR_RTOL * s[0]))
    weakest = Vt[rank:] if rank < 6 else Vt[-1:]
    condition = float(s[0] / s[-1]) if s[-1] > SINGULAR_RTOL * s[0] else float("inf")
    return Conditioning(s, condition, rank, weakest, rho)


def describe_motions(basis: np.ndarray) -> str:
    """The span of the unit twists ``basis`` (k, 6) in words: the coordinate motions inside it ("rotations
    about x, y and z"), else each twist (:func:`describe_twist`)."""
    basis = np.atleast_2d(basis)
    inside = [j for j in range(6) if np.linalg.norm(basis @ np.eye(6)[j]) > 0.99]
    if len(inside) < basis.shape[0]:
        return "; ".join(describe_twist(t) for t in basis)
    moves = [_AXES[j] for j in inside if j < 3]
    turns = [_AXES[j - 3] for j in inside if j >= 3]

    def listed(names: list[str]) -> str:
        return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]

    parts = []
    if turns:
        parts.append(f"{'a rotation' if len(turns) == 1 else 'rotations'} about {listed(turns)}")
    if moves:
        parts.append(f"{'a translation' if len(moves) == 1 else 'translations'} along {listed(moves)}")
    return " and ".join(parts)


def describe_twist(t: np.ndarray, tol: float = 0.15) -> str:
    """A unit twist [v; rho w] (6,) in words: "a translation along x", "a rotation about z (yaw)", or both.

    Components below ``tol`` of the twist's largest are left out.
    """
    t = np.asarray(t, float)
    t = t / max(float(np.abs(t).max()), 1e-300)
    t = t if t[np.argmax(np.abs(t))] > 0 else -t

    def direction(u: np.ndarray) -> str:
        kept = [(abs(c), f"{'-' if c < 0 else ''}{axis}") for c, axis in zip(u, _AXES, strict=True) if abs(c) >= tol]
        if len(kept) == 1:
            return kept[0][1].lstrip("-")
        return "(" + ", ".join(f"{c:.2f}" for c in u / np.linalg.norm(u)) + ")"

    v, w = t[:3], t[3:]
    parts = []
    if np.abs(w).max() >= tol:
        named = {"x": " (roll)", "y": " (pitch)", "z": " (yaw)"}
        axis = direction(w)
        parts.append(f"a rotation about {axis}{named.get(axis, '')}")
    if np.abs(v).max() >= tol:
        parts.append(f"a translation along {direction(v)}")
    return " with ".join(parts) if parts else "no motion"


__all__ = [
    "NEARLY_SINGULAR_CONDITION",
    "SINGULAR_RTOL",
    "Conditioning",
    "conditioning",
    "describe_motions",
    "describe_twist",
]
