"""Winches and cables sized from a robot's tension limits and mass, where its file gives none.

A robot file that states only its geometry, mass and tension limits still
needs cables and winches to simulate. Each field below that the file leaves
out is derived, cable by cable, by a rule a winch designer would use (every
constant is named here and in docs/robots.md):

  * rope: a fibre or wire rope whose working stress at ``f_max`` is
    :data:`ROPE_WORKING_STRESS`: diameter d = sqrt(4 f_max / (pi sigma_w)),
    axial stiffness EA = E_rope pi d^2 / 4 = f_max E_rope / sigma_w
    (:data:`ROPE_MODULUS`; 333 f_max, the seed's 0.8 mm UHMWPE at 60 N);
  * cable damping: a relaxation time c / k of :data:`CABLE_DAMPING_TIME`
    (cable_damping = c l0 = tau EA, the seed's 0.25 ms);
  * drum radius rho = max(:data:`DRUM_TO_ROPE` d, :data:`MIN_DRUM_RADIUS`)
    (D/d = 20, the usual lower bound for a rope's bending life);
  * torque limit tau_max = :data:`TORQUE_MARGIN` rho f_max: the motor holds
    f_max with half again to accelerate the drum and overcome friction;
  * rotor and drum inertia J = rho^2 m_r, the reflected mass m_r half the
    platform's mass per cable (:data:`REFLECTED_MASS_RATIO` m / n: a light,
    direct-drive winch; a winch much heavier than its share of the platform
    cannot follow the platform ringing on its cables, so no controller on it
    can damp that ringing);
  * friction: Coulomb tau_c = 2 % of the torque that holds the platform's
    weight share, rho m g / n, and viscous friction of the same torque at 1 m/s
    of cable (friction scales with the load a winch carries: tied to f_max
    instead, an oversized winch's friction, 1 kN winches on a 1 kg platform,
    is larger than the tensions it has to hold).

The rule reproduces the seed robot's hand-picked winches within a factor of
about two (docs/robots.md has the table for every preset).
"""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81
"""m/s^2."""

ROPE_WORKING_STRESS = 300e6
"""Pa: the rope's stress at f_max (a breaking stress of about 1.5 GPa with a safety factor of 5)."""
ROPE_MODULUS = 100e9
"""Pa: the rope's effective axial modulus (UHMWPE braid or steel wire rope, about 100 GPa)."""
CABLE_DAMPING_TIME = 2.5e-4
"""s: the cable's relaxation time c / k."""
DRUM_TO_ROPE = 10.0
"""The drum radius in rope diameters (D/d = 20)."""
MIN_DRUM_RADIUS = 0.010
"""m: the smallest drum."""
TORQUE_MARGIN = 1.5
"""The torque limit over the torque that holds f_max."""
REFLECTED_MASS_RATIO = 0.5
"""Each winch's inertia reflected to its cable, J / rho^2, over the platform's mass per cable (m / n)."""
FRICTION_FRACTION = 0.02
"""Coulomb friction (and viscous at 1 m/s of cable) as a fraction of the torque holding the weight share m g / n."""
REFERENCE_CABLE_SPEED = 1.0
"""m/s: the cable speed at which the viscous friction torque equals the Coulomb friction's."""

WINCH_FIELDS = (
    "cable_EA",
    "cable_damping",
    "spool_radius",
    "rotor_inertia",
    "spool_viscous_friction",
    "spool_coulomb_friction",
    "torque_max",
)
"""The robot fields this rule derives when a robot file leaves them out."""


def rope_diameter(f_max: np.ndarray) -> np.ndarray:
    """(n,) the rope diameter (m) whose working stress at f_max (n,) (N) is :data:`ROPE_WORKING_STRESS`."""
    return np.sqrt(4.0 * np.asarray(f_max, float) / (np.pi * ROPE_WORKING_STRESS))


def size_winches(f_max: np.ndarray, mass: float, given: dict | None = None) -> dict[str, np.ndarray]:
    """The winch fields (each (n,)) of a robot with tension limits ``f_max`` (n,) (N) and platform ``mass`` (kg).

    Fields in ``given`` (a robot file's explicit values, scalars or (n,)) win;
    the derived ones use them where a rule depends on another field (a given
    drum radius sets the torque limit and the inertia).
    """
    given = {k: v for k, v in (given or {}).items() if v is not None}
    f_max = np.asarray(f_max, float)
    n = f_max.size

    def field(name: str, rule) -> np.ndarray:
        if name in given:
            return np.broadcast_to(np.asarray(given[name], float), (n,)).copy()
        return np.broadcast_to(np.asarray(rule(), float), (n,)).copy()

    d = rope_diameter(f_max)
    share = float(mass) * GRAVITY / n  # the weight each cable holds on average (N)
    EA = field("cable_EA", lambda: f_max * ROPE_MODULUS / ROPE_WORKING_STRESS)
    rho = field("spool_radius", lambda: np.maximum(DRUM_TO_ROPE * d, MIN_DRUM_RADIUS))
    torque = field("torque_max", lambda: TORQUE_MARGIN * rho * f_max)
    return {
        "cable_EA": EA,
        "cable_damping": field("cable_damping", lambda: CABLE_DAMPING_TIME * EA),
        "spool_radius": rho,
        "rotor_inertia": field("rotor_inertia", lambda: rho**2 * REFLECTED_MASS_RATIO * float(mass) / n),
        "spool_viscous_friction": field(
            "spool_viscous_friction", lambda: FRICTION_FRACTION * rho * share * rho / REFERENCE_CABLE_SPEED
        ),
        "spool_coulomb_friction": field("spool_coulomb_friction", lambda: FRICTION_FRACTION * rho * share),
        "torque_max": torque,
    }


__all__ = ["WINCH_FIELDS", "rope_diameter", "size_winches"]
