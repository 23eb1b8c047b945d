"""The cable-robot model: anchors, limits, platform inertia, cables and winches.

Frames: W is the world frame, fixed to the robot's frame (z up); P is the
platform (end-effector) frame, whose origin Po is the point the pose refers to.
All quantities are SI (m, kg, N, s, rad).

Notation (the paper's): U_i are the frame anchors (the points where cable i
leaves the frame, or the pulley's swivel point), S_i the platform anchors, l_i
the cable lengths.
"""

from __future__ import annotations

import dataclasses
import difflib
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.multibody.tree import RotationalInertia

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import RobotFileError, RobotModelError
from cdpr_drake.common.input_checks import MAX_COORDINATE
from cdpr_drake.model import presets, robot_files
from cdpr_drake.model.winch_sizing import WINCH_FIELDS, size_winches

GRAVITY_W = np.array([0.0, 0.0, -9.81])
"""Gravitational acceleration in W (m/s^2)."""

PER_CABLE_SCALARS = ("pulley_radii", "f_min", "f_max", "length_min", "length_max", *WINCH_FIELDS, "cable_weight")
"""The fields holding one number per cable, (n,).

The winch fields are :data:`cdpr_drake.model.winch_sizing.WINCH_FIELDS`."""

# Anchors closer than this are taken as coincident (m).
_COINCIDENT_TOL = 1e-9


RANGES: dict[str, tuple[float, float, str]] = {
    "frame_anchors": (-MAX_COORDINATE, MAX_COORDINATE, "m"),
    "platform_anchors": (-1e3, 1e3, "m"),
    "pulley_radii": (0.0, 100.0, "m"),
    "pulley_axes": (-1e3, 1e3, ""),
    "f_min": (0.0, 1e8, "N"),
    "f_max": (0.0, 1e8, "N"),
    "length_min": (0.0, 1e5, "m"),
    "length_max": (0.0, 1e5, "m"),
    "mass": (0.0, 1e6, "kg"),
    "p_PoPcm_P": (-1e3, 1e3, "m"),
    "I_PPcm_P": (-1e9, 1e9, "kg m^2"),
    "frame_box": (-MAX_COORDINATE, MAX_COORDINATE, "m"),
    "platform_box": (-1e3, 1e3, "m"),
    "home_pose": (-MAX_COORDINATE, MAX_COORDINATE, ""),
    "cable_EA": (0.0, 1e12, "N"),
    "cable_damping": (0.0, 1e9, "N s"),
    "spool_radius": (0.0, 10.0, "m"),
    "rotor_inertia": (0.0, 1e6, "kg m^2"),
    "spool_viscous_friction": (0.0, 1e6, "N m s/rad"),
    "spool_coulomb_friction": (0.0, 1e6, "N m"),
    "torque_max": (0.0, 1e9, "N m"),
    "cable_weight": (0.0, 1e4, "N/m"),
}
"""The physical range [lo, hi] and unit of every numeric field: beyond it a value is a typo, not a robot."""

POSITIVE_MIN: dict[str, float] = {
    "mass": 1e-6,
    "cable_EA": 1e-3,
    "spool_radius": 1e-5,
    "rotor_inertia": 1e-12,
    "torque_max": 1e-9,
}
"""The least value of each field that must be positive: a 1 mg platform, a cable of EA 1 mN (far below
fishing line's 15 N), a 10 um drum, a rotor of 1e-12 kg m^2 (a watch motor's is 1e-10), 1 nN m of torque.
Below it a value is a typo, and one of 1e-300 would stall the cable step's design in subnormal arithmetic."""


def _check_positive(name: str, value: np.ndarray) -> None:
    """Raises unless every entry of ``value`` is at least :data:`POSITIVE_MIN` [name]."""
    least = float(np.min(value))
    if least < POSITIVE_MIN[name]:
        unit = RANGES[name][2]
        raise RobotModelError(
            f"field '{name}': must be positive and at least {POSITIVE_MIN[name]:g} {unit}, got {least:.4g} {unit}"
        )


def _check_inertia(I_PPcm_P: np.ndarray) -> None:
    """Raises unless ``I_PPcm_P`` (3, 3) is a rigid body's rotational inertia: symmetric, principal moments
    positive, and Drake's ``RotationalInertia::CouldBePhysicallyValid`` (each principal moment at most the
    sum of the other two, the triangle inequality every real mass distribution meets)."""
    scale = float(np.max(np.abs(I_PPcm_P)))
    if not np.allclose(I_PPcm_P, I_PPcm_P.T, rtol=0.0, atol=1e-12 * max(scale, 1.0)):
        raise RobotModelError("field 'I_PPcm_P': must be symmetric")
    moments = np.linalg.eigvalsh(I_PPcm_P)
    if moments[0] <= 0:
        raise RobotModelError(
            f"field 'I_PPcm_P': must be positive definite (a principal moment is {moments[0]:.4g} kg m^2)"
        )
    I = I_PPcm_P
    if not RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]).CouldBePhysicallyValid():
        raise RobotModelError(
            "field 'I_PPcm_P': not a rigid body's inertia: its principal moments "
            f"{', '.join(f'{m:.4g}' for m in moments)} kg m^2 break the triangle inequality "
            "(the largest must not exceed the sum of the other two)"
        )


def _contiguous(a: np.ndarray) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=float)
    out.flags.writeable = False
    return out


def _as_array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Returns ``value`` as a read-only float array of ``shape`` within :data:`RANGES`, or raises.

    A scalar is broadcast to ``shape`` when ``shape`` is a vector shape.
    """
    lo, hi, unit = RANGES[name]
    array = input_checks.array(
        value, f"field '{name}'", RobotModelError, shape, lo, hi, unit, broadcast=len(shape) == 1
    )
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class CableGeometry:
    """Where the cables attach, as the contiguous float64 arrays the compiled kernels take.

    Attributes:
        U: (n, 3) p_WUi, the frame anchors (pulley swivel points) in W (m).
        S: (n, 3) p_PoSi_P, the platform anchors in P (m).
        r: (n,) pulley radii (m); 0 is a point anchor.
        k: (n, 3) unit pulley swivel axes in W.
    """

    U: np.ndarray
    S: np.ndarray
    r: np.ndarray
    k: np.ndarray

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(U, S, r, k), the kernels' first four arguments."""
        return self.U, self.S, self.r, self.k


@dataclass(frozen=True, eq=False)
class CableRobot:
    """A spatial cable-driven parallel robot with n >= 6 cables.

    Only the anchors are required; every other field has a default that suits
    a small laboratory robot. Arrays are stored read-only; use
    :meth:`replace` to derive a modified robot.

    Attributes:
        frame_anchors: (n, 3) U_i, the frame anchor of each cable, in W (m).
            For a cable with a pulley, the pulley's swivel point, where the
            cable enters the pulley.
        platform_anchors: (n, 3) S_i, the platform anchor of each cable, in P (m).
        pulley_radii: (n,) pulley radius of each cable (m); 0 is a point anchor.
        pulley_axes: (n, 3) unit swivel axis of each pulley in W, the direction
            the cable travels as it enters the pulley at U_i (CASPR's
            ``cable_entry_vector``). Unused where the radius is 0.
        f_min, f_max: (n,) tension limits (N), 0 <= f_min < f_max.
        length_min, length_max: (n,) cable length limits (m).
        mass: platform mass (kg), > 0.
        p_PoPcm_P: (3,) platform centre of mass from Po, in P (m).
        I_PPcm_P: (3, 3) platform rotational inertia about its centre of mass,
            in P (kg m^2), symmetric positive definite.
        frame_box: (2, 3) lower and upper corner of the frame's drawing box, in W.
        platform_box: (2, 3) lower and upper corner of the platform's box, in P.
        home_pose: (6,) [x, y, z, roll, pitch, yaw] of the home pose.
        cable_names: n names.
        name: the robot's name.
        cable_EA: axial stiffness E A of each cable (N); k_i = EA / l0_i.
        cable_damping: (n,) axial damping of each cable per unit length, c l0
            (N s); the damper is c = cable_damping / l0 (N s/m).
        spool_radius: (n,) winch drum radius (m).
        rotor_inertia: (n,) winch rotor and drum inertia about its axis (kg m^2).
        spool_viscous_friction: (n,) (N m s/rad).
        spool_coulomb_friction: (n,) (N m).
        torque_max: (n,) winch torque limit (N m).
        cable_weight: (n,) the cable's weight per unstretched metre w (N/m); 0 (the default): a
            massless cable. With it the cables sag (:mod:`cdpr_drake.cables.catenary`, :mod:`cdpr_drake.cables.sag`).
        derived_fields: the winch fields (:data:`cdpr_drake.model.winch_sizing.WINCH_FIELDS`) that were not
            given and were sized from ``f_max`` and ``mass`` by :func:`cdpr_drake.model.winch_sizing.size_winches`
            (set by the constructor; any value passed is replaced).

    The cable and winch fields (``cable_EA`` to ``torque_max``) default to None: sized from the
    tension limits and the mass (:mod:`cdpr_drake.model.winch_sizing`).
    """

    frame_anchors: np.ndarray
    platform_anchors: np.ndarray
    pulley_radii: Any = 0.0
    pulley_axes: Any = None
    f_min: Any = 1.0
    f_max: Any = 100.0
    length_min: Any = 0.0
    length_max: Any = 1e3
    mass: float = 1.0
    p_PoPcm_P: Any = (0.0, 0.0, 0.0)
    I_PPcm_P: Any = None
    frame_box: Any = None
    platform_box: Any = None
    home_pose: Any = None
    cable_names: Any = None
    name: str = "robot"
    cable_EA: Any = None
    cable_damping: Any = None
    spool_radius: Any = None
    rotor_inertia: Any = None
    spool_viscous_friction: Any = None
    spool_coulomb_friction: Any = None
    torque_max: Any = None
    cable_weight: Any = 0.0
    extra: dict = field(default_factory=dict, repr=False)
    derived_fields: tuple = field(default=(), repr=False, compare=False)

    # ------------------------------------------------------------------ set-up
    def __post_init__(self) -> None:
        set_ = object.__setattr__
        U = _as_array("frame_anchors", self.frame_anchors, (None, 3))
        n = U.shape[0]
        if n < 6:
            raise RobotModelError(f"field 'frame_anchors': a spatial robot needs at least 6 cables, got {n}")
        set_(self, "frame_anchors", _as_array("frame_anchors", U, (n, 3)))
        set_(self, "platform_anchors", _as_array("platform_anchors", self.platform_anchors, (n, 3)))
        _check_distinct_cables(self.frame_anchors, self.platform_anchors)

        mass = _as_array("mass", self.mass, ())
        _check_positive("mass", mass)
        set_(self, "mass", float(mass))
        missing = tuple(name for name in WINCH_FIELDS if getattr(self, name) is None)
        if missing:  # sized from the tension limits and the mass (cdpr_drake.model.winch_sizing)
            f_max = _as_array("f_max", self.f_max, (n,))
            given = {name: _as_array(name, getattr(self, name), (n,)) for name in WINCH_FIELDS if name not in missing}
            for name, value in size_winches(f_max, self.mass, given).items():
                set_(self, name, value)
        set_(self, "derived_fields", missing or tuple(self.derived_fields))

        vector_fields = PER_CABLE_SCALARS
        for name in vector_fields:
            set_(self, name, _as_array(name, getattr(self, name), (n,)))
        for name in vector_fields:
            if np.any(getattr(self, name) < 0):
                raise RobotModelError(f"field '{name}': must not be negative")
        for name in ("cable_EA", "spool_radius", "rotor_inertia", "torque_max"):
            _check_positive(name, getattr(self, name))
        bad = np.flatnonzero(self.f_min >= self.f_max)
        if bad.size:
            i = bad[0]
            raise RobotModelError(
                f"field 'f_min': f_min ({self.f_min[i]:g} N) must be below f_max ({self.f_max[i]:g} N) for cable {i}"
            )
        bad = np.flatnonzero(self.length_min >= self.length_max)
        if bad.size:
            raise RobotModelError(f"field 'length_min': must be below length_max for cable {bad[0]}")

        axes = np.tile([0.0, 0.0, 1.0], (n, 1)) if self.pulley_axes is None else self.pulley_axes
        axes = _as_array("pulley_axes", axes, (n, 3))
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-12):
            raise RobotModelError("field 'pulley_axes': an axis has zero length")
        axes = axes / norms[:, None]
        axes.setflags(write=False)
        set_(self, "pulley_axes", axes)

        set_(self, "p_PoPcm_P", _as_array("p_PoPcm_P", self.p_PoPcm_P, (3,)))

        if self.platform_box is None:
            lo, hi = self.platform_anchors.min(axis=0), self.platform_anchors.max(axis=0)
            pad = np.maximum(0.0, 0.01 - (hi - lo)) / 2
            set_(self, "platform_box", np.array([lo - pad, hi + pad]))
        set_(self, "platform_box", _as_array("platform_box", self.platform_box, (2, 3)))
        if self.frame_box is None:
            # The anchors' box, grown to hold the platform at home (a suspended
            # robot's anchors alone give a box of no height).
            points = U
            if self.home_pose is not None:
                home = _as_array("home_pose", self.home_pose, (6,))
                points = np.vstack([U, home[:3] + self.platform_box])
            set_(self, "frame_box", np.array([points.min(axis=0), points.max(axis=0)]))
        set_(self, "frame_box", _as_array("frame_box", self.frame_box, (2, 3)))
        for name in ("platform_box", "frame_box"):
            box = getattr(self, name)
            if np.any(box[0] > box[1]):
                raise RobotModelError(f"field '{name}': lower corner above upper corner")

        if self.I_PPcm_P is None:
            size = self.platform_box[1] - self.platform_box[0]
            a2, b2, c2 = size**2
            set_(self, "I_PPcm_P", self.mass / 12 * np.diag([b2 + c2, a2 + c2, a2 + b2]))
        inertia = _as_array("I_PPcm_P", self.I_PPcm_P, (3, 3))
        _check_inertia(inertia)
        set_(self, "I_PPcm_P", inertia)

        if self.home_pose is None:
            p = U.mean(axis=0) - self.platform_anchors.mean(axis=0)
            set_(self, "home_pose", np.r_[p, 0.0, 0.0, 0.0])
        set_(self, "home_pose", _as_array("home_pose", self.home_pose, (6,)))

        names = [f"cable_{i}" for i in range(n)] if self.cable_names is None else self.cable_names
        if not isinstance(names, list | tuple | np.ndarray) or len(names) != n:
            raise RobotModelError(f"field 'cable_names': expected a list of {n} names, got {input_checks.short(names)}")
        names = tuple(str(input_checks.string(s, "field 'cable_names'", RobotModelError, 80)) for s in names)
        if len(set(names)) != n:
            raise RobotModelError("field 'cable_names': names must be unique")
        set_(self, "cable_names", names)
        input_checks.string(self.name, "field 'name'", RobotModelError)
        angles = np.abs(self.home_pose[3:])
        if np.any(angles > 2 * np.pi):
            raise RobotModelError(f"field 'home_pose': an angle of {angles.max():.4g} rad is beyond one turn")

        set_(
            self,
            "_geometry",
            CableGeometry(
                *(
                    _contiguous(a)
                    for a in (self.frame_anchors, self.platform_anchors, self.pulley_radii, self.pulley_axes)
                )
            ),
        )

    # -------------------------------------------------------------- properties
    @property
    def geometry(self) -> CableGeometry:
        """The cables' attachment geometry (frozen, contiguous), as the kernels take it."""
        return self._geometry  # type: ignore[attr-defined]

    @property
    def n_cables(self) -> int:
        """The number of cables n."""
        return self.frame_anchors.shape[0]

    @property
    def redundancy(self) -> int:
        """Degree of redundancy n - 6 (0: not redundant, tensions not adjustable)."""
        return self.n_cables - 6

    @property
    def has_pulleys(self) -> bool:
        """True if any cable wraps a pulley of non-zero radius."""
        return bool(np.any(self.pulley_radii > 0))

    def subset(self, keep: Any) -> CableRobot:
        """The robot with only the cables ``keep`` (indices or an (n,) bool mask), e.g. after a failure."""
        idx = np.arange(self.n_cables)[np.asarray(keep)]
        per_cable = {f: np.asarray(getattr(self, f))[idx] for f in PER_CABLE_SCALARS}
        return self.replace(
            frame_anchors=self.frame_anchors[idx],
            platform_anchors=self.platform_anchors[idx],
            pulley_axes=self.pulley_axes[idx],
            cable_names=[self.cable_names[i] for i in idx],
            **per_cable,
        )

    def replace(self, **changes: Any) -> CableRobot:
        """Returns a copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    # ---------------------------------------------------------------- presets
    @staticmethod
    def preset(name: str = "seed") -> CableRobot:
        """Returns a built-in robot: ``"seed"``, ``"seed_crossed"`` or ``"ipanema2"``."""
        try:
            factory = presets.PRESETS[name]
        except KeyError:
            raise RobotModelError(
                f"unknown robot preset '{name}'; choose one of {', '.join(sorted(presets.PRESETS))}"
            ) from None
        return CableRobot(**factory())

    @staticmethod
    def from_yaml(path: str) -> CableRobot:
        """Reads a robot from a YAML file (see :mod:`cdpr_drake.model.robot_files`)."""
        return _built(robot_files.fields_from_yaml(path, _FIELD_NAMES), path)

    @staticmethod
    def from_dict(data: Any, source: str = "robot") -> CableRobot:
        """A robot from the YAML schema's mapping; errors name ``source``."""
        return _built(robot_files.fields_from_dict(data, _FIELD_NAMES, source), source)

    def to_yaml(self, path: str | None = None) -> str:
        """Writes the robot as YAML to ``path`` (if given) and returns the text."""
        return robot_files.robot_to_yaml(self, path)

    @staticmethod
    def from_caspr(bodies_xml: str, cables_xml: str, cable_set: str | None = None) -> CableRobot:
        """Reads a single-link spatial robot from CASPR's bodies and cables XML."""
        return _built(robot_files.fields_from_caspr(bodies_xml, cables_xml, cable_set), cables_xml)

    @staticmethod
    def load(name_or_file: str) -> CableRobot:
        """A preset by name, or a robot file (``.yaml``/``.yml``)."""
        if name_or_file in presets.PRESETS:
            return CableRobot.preset(name_or_file)
        if not os.path.exists(name_or_file):
            close = difflib.get_close_matches(name_or_file, list(presets.PRESETS), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise RobotFileError(
                f"{input_checks.short(name_or_file)}: no such robot file, and not a preset "
                f"(the presets are {', '.join(presets.PRESETS)}){hint}"
            )
        return CableRobot.from_yaml(name_or_file)


_FIELD_NAMES = {f.name for f in dataclasses.fields(CableRobot)}


def _built(fields: dict, source: str) -> CableRobot:
    """CableRobot(**fields), its model errors reported as errors of the file ``source``."""
    try:
        return CableRobot(**fields)
    except RobotModelError as e:
        raise RobotFileError(f"{source}: {e}") from None


def _check_distinct_cables(U: np.ndarray, S: np.ndarray) -> None:
    """Raises if two cables share both anchors (a duplicated cable).

    Shared frame anchors or shared platform anchors alone are legitimate (CASPR's
    FAST and NIST RoboCrane models have them).
    """

    def close(points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2) < _COINCIDENT_TOL

    i, j = np.nonzero(np.triu(close(U) & close(S), k=1))
    if i.size:
        raise RobotModelError(
            f"field 'frame_anchors': cables {i[0]} and {j[0]} have coincident anchors "
            f"(U at {U[i[0]].tolist()}, S at {S[i[0]].tolist()})"
        )
