"""The plant's cable laws as strategies, and the winches' compiled tick (no Diagram here).

A plant cable law is one :class:`CableLaw`: its name, the extra state it keeps per cable (the
catenary's warm start (H, V)), that state's initial value, its tensions at one state, its compiled
tick, and whether it takes pulleys. :data:`PLANT_CABLE_LAWS` is the registry every list of plant
cable models derives from (the settings' choices, the docs' table); the controller's nominal models
(:data:`NOMINAL_CABLE_MODELS`) are another list, since they are planning laws, not plant laws.

The tick is the winches' whole cable step in one compiled call on plain arrays (a NamedTuple costs
about 7 us to pass from Python, a call on a few arrays about 1 us):

  * every control period (``latch``): the drivers latch the command clipped to the torque limit and
    the encoders sample the spool angles (:func:`cdpr_drake.cables.winch_law.encoder_sample`);
  * every cable step: the law's tensions and their force F_P on the platform at the step's start,
    then the spools stepped by semi-implicit Euler (:func:`cdpr_drake.cables.winch_law.spool_step`).

The winch state z is one vector, laid out by :class:`WinchStateLayout`:
[spool_state (2n); spool_torques (n); measured_spool_state (2n); cable_tensions (n);
generalized_force (6); the law's extra state (e n)].

Adding a law: write its tensions kernel on a :class:`~cdpr_drake.cables.winch_law.WinchModel`
(as :func:`~cdpr_drake.cables.winch_law.cable_tensions_catenary`), its tick beside the two below,
and one :class:`CableLaw` entry in :data:`PLANT_CABLE_LAWS` (docs/architecture.md walks through it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from cdpr_drake.cables.winch_law import (
    WinchModel,
    cable_tensions,
    cable_tensions_catenary,
    encoder_sample,
    latch_torque,
    spool_step,
    unpack,
)
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.robot import CableRobot

_JIT = dict(cache=True, nogil=True, error_model="numpy")

TICK_SETTINGS = ("time_step", "encoder_step", "filter_alpha", "filter_gain", "omega_eps")
"""The tick's scalar settings vector c, in this order: the cable step h (s), the encoder's angle step
q (rad; 0: exact), the speed filter's alpha and gain (1/s), the Coulomb smoothing speed (rad/s)."""

DRIVE_ROWS = ("torque_limit", "encoder_offset", "intact", "ea_scale")
"""The rows of the tick's drive array (4, n): the torque limits (N m), the encoder offsets (rad: slips
and noise), 1.0 for an intact cable (0.0 broken), and each cable's EA scale (the run's draw)."""


@dataclass(frozen=True)
class WinchStateLayout:
    """Where each part of the winch state z lies (see the module docstring); ``extra`` per cable."""

    n: int
    extra: int = 0

    @property
    def parts(self) -> dict[str, slice]:
        """Each part's slice of z, in order: the station's output names and ``law_state``."""
        n, out, start = self.n, {}, 0
        for name, size in (
            ("spool_state", 2 * n),
            ("spool_torques", n),
            ("measured_spool_state", 2 * n),
            ("cable_tensions", n),
            ("generalized_force", 6),
            ("law_state", self.extra * n),
        ):
            out[name] = slice(start, start + size)
            start += size
        return out

    @property
    def size(self) -> int:
        return (6 + self.extra) * self.n + 6


@njit(**_JIT)
def _drive_tick(c, drive, cmd, latch, z, n):
    """The latch and the encoder sample of a control tick (see the module docstring)."""
    if latch:
        latch_torque(cmd, drive[0], z[2 * n : 3 * n])
        encoder_sample(z[0 : 2 * n], drive[1], c[1], c[2], c[3], z[3 * n : 5 * n], z[3 * n : 5 * n])


@njit(**_JIT)
def tick_straight(P, c, drive, x_P, cmd, latch, z):
    """One cable step of the straight elastic cables: z (see :class:`WinchStateLayout`) in place; the slack count.

    Args:
        P: (n, 18) packed model (:func:`cdpr_drake.cables.winch_law.pack`); c: (5,) :data:`TICK_SETTINGS`;
            drive: (4, n) :data:`DRIVE_ROWS`.
        x_P: (13,) the platform's state; cmd: (n,) the torque command (read only when ``latch``).
    """
    n = P.shape[0]
    _drive_tick(c, drive, cmd, latch, z, n)
    m = unpack(P, c[4], drive[3])
    spool = z[0 : 2 * n]
    slack = cable_tensions(m, x_P, spool, drive[2], z[5 * n : 6 * n], z[6 * n : 6 * n + 6])
    spool_step(m, spool, z[2 * n : 3 * n], z[5 * n : 6 * n], c[0], spool)
    return slack


@njit(**_JIT)
def tick_catenary(P, c, drive, x_P, cmd, latch, z):
    """:func:`tick_straight` with elastic catenaries; the law's state (2n) holds each cable's (H, V) warm start."""
    n = P.shape[0]
    _drive_tick(c, drive, cmd, latch, z, n)
    m = unpack(P, c[4], drive[3])
    spool = z[0 : 2 * n]
    HV = z[6 * n + 6 : 8 * n + 6].reshape((n, 2))
    slack = cable_tensions_catenary(m, x_P, spool, drive[2], HV, z[5 * n : 6 * n], z[6 * n : 6 * n + 6])
    spool_step(m, spool, z[2 * n : 3 * n], z[5 * n : 6 * n], c[0], spool)
    return slack


def _straight_tensions(m: WinchModel, x_P, spool, intact, law_state):
    tensions, F_P = np.empty(m.n), np.empty(6)
    slack = cable_tensions(m, x_P, spool, intact, tensions, F_P)
    return tensions, F_P, slack


def _catenary_tensions(m: WinchModel, x_P, spool, intact, law_state):
    tensions, F_P = np.empty(m.n), np.empty(6)
    HV = np.ascontiguousarray(law_state, dtype=float).reshape(m.n, 2)
    slack = cable_tensions_catenary(m, x_P, spool, intact, HV, tensions, F_P)
    return tensions, F_P, slack


@dataclass(frozen=True)
class CableLaw:
    """A plant cable law (see the module docstring).

    Attributes:
        name: its settings name (``cable_model:``).
        extra: extra state per cable (the catenary's (H, V): 2).
        initial_extra: (n,) -> (extra n,) the extra state's initial value (a cold start).
        tensions: (model, x_P (13,), spool (2n,), intact (n,), law_state) -> (tensions (n,), F_P (6,),
            slack count) at one state; fills ``law_state`` in place where the law warm-starts.
        tick: the compiled cable step (signature of :func:`tick_straight`).
        point_anchors_only: the law takes point anchors (no pulleys).
    """

    name: str
    extra: int
    initial_extra: Callable[[int], np.ndarray]
    tensions: Callable
    tick: Callable
    point_anchors_only: bool = False

    def check(self, robot: CableRobot) -> None:
        """ConfigError if ``robot`` has what this law cannot model (pulleys, for a point-anchor law)."""
        if self.point_anchors_only and robot.has_pulleys:
            raise ConfigError(
                f"cable_model {self.name!r}: robot '{robot.name}' has pulleys, and the {self.name} law takes point "
                "anchors; use 'straight'"
            )


PLANT_CABLE_LAWS: dict[str, CableLaw] = {
    law.name: law
    for law in (
        CableLaw("straight", 0, lambda n: np.zeros(0), _straight_tensions, tick_straight),
        # Irvine's elastic catenary (heavy, sagging cables; with cable_weight 0 the straight cable).
        CableLaw("catenary", 2, lambda n: np.full(2 * n, -1.0), _catenary_tensions, tick_catenary, True),
    )
}  # fmt: skip
"""The plant's cable laws by name."""

NOMINAL_CABLE_MODELS = ("straight", "catenary")
"""The controller's nominal cable models: "straight" pays out the straight stretched lengths, "catenary"
plans on the catenaries' end tangents and pays out the sag-aware lengths (:mod:`cdpr_drake.cables.sag`)."""


def plant_cable_law(name: str) -> CableLaw:
    """The plant cable law ``name``; ConfigError naming the choices for any other."""
    law = PLANT_CABLE_LAWS.get(name) if isinstance(name, str) else None
    if law is None:
        raise ConfigError(f"cable_model {name!r}: expected one of {', '.join(PLANT_CABLE_LAWS)}")
    return law


def check_cable_models(robot: CableRobot, plant: str, nominal: str) -> None:
    """ConfigError if the plant's or the nominal cable model cannot model ``robot`` (the one place it is checked)."""
    plant_cable_law(plant).check(robot)
    if nominal not in NOMINAL_CABLE_MODELS:
        raise ConfigError(f"nominal_cable_model {nominal!r}: expected one of {', '.join(NOMINAL_CABLE_MODELS)}")
    if nominal == "catenary":
        PLANT_CABLE_LAWS["catenary"].check(robot)


__all__ = [
    "DRIVE_ROWS",
    "NOMINAL_CABLE_MODELS",
    "PLANT_CABLE_LAWS",
    "TICK_SETTINGS",
    "CableLaw",
    "WinchStateLayout",
    "check_cable_models",
    "plant_cable_law",
    "tick_catenary",
    "tick_straight",
]
