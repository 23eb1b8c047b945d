"""Payloads the platform picks up and puts down, and the wrench they and the platform's motion need.

A :class:`PayloadSchedule` says which payload is carried when: payload k,
a rigid body of mass ``mass[k]`` (kg) with its centre of mass at
``p_PoPayload_P[k]`` (m, in the platform frame P), is carried from
``t_on[k]`` to ``t_off[k]`` (s). :func:`motion_wrench` is the wrench the
cables must supply along a sampled motion (gravity plus the d'Alembert
terms) with a fixed payload or a schedule; the trajectory checker and the
controller's feed-forward both use it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr_drake.common.errors import TrajectoryError
from cdpr_drake.kinematics.pose import rotation_matrices
from cdpr_drake.model.robot import GRAVITY_W, CableRobot
from cdpr_drake.statics.tensions import gravity_wrench, inertial_wrenches


@dataclass(frozen=True)
class PayloadSchedule:
    """Payloads carried one after another (K of them), each as a point mass rigidly held by P."""

    t_on: np.ndarray  # (K,) s
    t_off: np.ndarray  # (K,) s
    mass: np.ndarray  # (K,) kg
    p_PoPayload_P: np.ndarray  # (K, 3) m

    def __post_init__(self) -> None:
        for name in ("t_on", "t_off", "mass"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), float).reshape(-1))
        object.__setattr__(self, "p_PoPayload_P", np.asarray(self.p_PoPayload_P, float).reshape(-1, 3))
        k = self.t_on.size
        if not (self.t_off.size == self.mass.size == self.p_PoPayload_P.shape[0] == k):
            raise TrajectoryError("payload schedule: t_on, t_off, mass and p_PoPayload_P must have one row per payload")
        if np.any(self.t_off <= self.t_on) or np.any(self.t_on[1:] < self.t_off[:-1]) or np.any(self.mass < 0):
            raise TrajectoryError("payload schedule: intervals must be increasing and disjoint, masses non-negative")

    def index_at(self, t: np.ndarray) -> np.ndarray:
        """The payload carried at each time (T,), or -1; carried on [t_on, t_off)."""
        t = np.atleast_1d(np.asarray(t, float))
        k = np.searchsorted(self.t_on, t, side="right") - 1
        carried = (k >= 0) & (t < self.t_off[np.clip(k, 0, None)])
        return np.where(carried, k, -1)

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Masses (T,) kg and centres p_PoPayload_P (T, 3) m carried at times t (zero when none)."""
        k = self.index_at(t)
        on = k >= 0
        mass = np.where(on, self.mass[np.clip(k, 0, None)], 0.0) if self.mass.size else np.zeros(k.size)
        p = self.p_PoPayload_P[np.clip(k, 0, None)] * on[:, None] if self.mass.size else np.zeros((k.size, 3))
        return mass, p


def motion_wrench(
    robot: CableRobot,
    t: np.ndarray,
    poses: np.ndarray,
    twists: np.ndarray,
    accelerations: np.ndarray,
    payload: float | PayloadSchedule = 0.0,
    include_inertia: bool = True,
) -> np.ndarray:
    """The wrench (T, 6) about Po in W the cables must balance: gravity and, if asked, inertia.

    Args:
        t: sample times (T,) s; poses (T, 6); twists [v_WPo; w_WP] (T, 6);
            accelerations [a_WPo; alpha_WP] (T, 6), all in W.
        payload: a mass (kg) lumped at the platform's centre of mass, or a
            schedule of point masses held at offsets in P.
    """
    if not isinstance(payload, PayloadSchedule):
        carried = robot if payload == 0 else robot.replace(mass=robot.mass + payload)
        w = np.atleast_2d(gravity_wrench(robot, poses, payload))
        if include_inertia:
            w = w + inertial_wrenches(carried, poses, accelerations, twists)
        return w
    w = np.atleast_2d(gravity_wrench(robot, poses))
    if include_inertia:
        w = w + inertial_wrenches(robot, poses, accelerations, twists)
    m, p_P = payload.at(t)
    r = np.einsum("tij,tj->ti", rotation_matrices(poses[:, 3:]), p_P)  # p_PoPayload in W
    a = np.zeros_like(r)
    if include_inertia:
        alpha, omega = accelerations[:, 3:], twists[:, 3:]
        a = accelerations[:, :3] + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    F = m[:, None] * (GRAVITY_W[None, :] - a)  # gravity plus d'Alembert force on the point mass
    return w + np.c_[F, np.cross(r, F)]
