"""Flags honest at the extremes (issue 26): every public numeric function, given a finite, huge, tiny, NaN or
infinite number in one argument, either raises the project's error naming that argument, or returns a
result whose ``converged`` / ``feasible`` / ``fit_ok`` is True only where everything it returns is finite."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdpr_drake import CableRobot, forward_kinematics, inverse_kinematics, jacobian
from cdpr_drake.cables.catenary import elastic_catenary
from cdpr_drake.cables.sag import sag_forward_kinematics, sag_inverse_kinematics, sag_tension_distribution
from cdpr_drake.calibration import calibrate_laser_plane, calibrate_self, laser_rig, simulate_laser_measurements
from cdpr_drake.common.errors import CdprError
from cdpr_drake.statics import tension_distribution
from cdpr_drake.statics.workspace import capacity_margin, sample_poses

SEED = CableRobot.preset("seed")
HEAVY = CableRobot.preset("building")  # the full-size house robot: steel cables that sag
HOME = SEED.home_pose.copy()
L_HOME = inverse_kinematics(SEED, HOME)
HEAVY_L0 = sag_inverse_kinematics(HEAVY, HEAVY.home_pose, np.full(HEAVY.n_cables, 2000.0))

EXTREMES = st.sampled_from([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e-300, -1e-300, 0.0, 1e8, -1e8])
NUMBERS = EXTREMES | st.floats(allow_nan=True, allow_infinity=True, width=64)
FLAGS = ("converged", "feasible", "fit_ok")


def _put(array, index: int, value: float) -> np.ndarray:
    a = np.array(array, dtype=float)
    a.flat[index % a.size] = value
    return a


def _arrays_of(result) -> list[np.ndarray]:
    if isinstance(result, tuple) and not dataclasses.is_dataclass(result):
        return [a for r in result for a in _arrays_of(r)]
    if dataclasses.is_dataclass(result):
        return [np.asarray(getattr(result, f.name)) for f in dataclasses.fields(result)]
    return [np.asarray(result)]


def _honest(result) -> None:
    """A flag that says the result holds is never next to a number that is not finite."""
    flags = [np.asarray(getattr(result, name)) for name in FLAGS if hasattr(result, name)]
    numbers = [a for a in _arrays_of(result) if a.dtype.kind == "f"]
    finite = all(np.all(np.isfinite(a)) for a in numbers)
    if flags:
        assert finite or not any(np.any(f) for f in flags), f"a flag is True beside non-finite numbers: {result}"
    else:
        assert finite, f"non-finite numbers and no flag that says so: {result}"


def _call(fn, argument: str):
    """The result, or None when ``fn`` raised the project's one-line error naming ``argument``."""
    try:
        result = fn()
    except CdprError as e:
        message = str(e)
        assert argument in message and "\n" not in message, f"error does not name {argument!r}: {message}"
        return None
    _honest(result)
    return result


@dataclasses.dataclass
class _Margin:
    """capacity_margin's (margin, closure): -inf is its documented value where closure is False."""

    margin: np.ndarray
    feasible: np.ndarray


def _margin(*args, **kwargs) -> _Margin:
    return _Margin(*capacity_margin(*args, **kwargs))


CASES = {
    "inverse_kinematics": ("pose", lambda i, v: inverse_kinematics(SEED, _put(HOME, i, v))),
    "jacobian": ("pose", lambda i, v: jacobian(SEED, _put(HOME, i, v))),
    "forward_kinematics lengths": ("lengths", lambda i, v: forward_kinematics(SEED, _put(L_HOME, i, v))),
    "forward_kinematics guess": ("initial_guess", lambda i, v: forward_kinematics(SEED, L_HOME, _put(HOME, i, v))),
    "tension_distribution pose": ("pose", lambda i, v: tension_distribution(SEED, _put(HOME, i, v))),
    "tension_distribution wrench": (
        "wrench",
        lambda i, v: tension_distribution(SEED, HOME, _put([0, 0, -5.0, 0, 0, 0], i, v)),
    ),
    "tension_distribution f_max": (
        "f_max",
        lambda i, v: tension_distribution(SEED, HOME, f_max=_put(SEED.f_max, i, v)),
    ),
    "tension_distribution payload": ("payload_mass", lambda i, v: tension_distribution(SEED, HOME, payload_mass=v)),
    "capacity_margin poses": ("poses", lambda i, v: _margin(SEED, _put(HOME, i, v)[None])),
    "capacity_margin box": (
        "wrench_half_widths",
        lambda i, v: _margin(SEED, HOME[None], _put(np.zeros(6), i, v)),
    ),
    "capacity_margin payload": ("payload_mass", lambda i, v: _margin(SEED, HOME[None], payload_mass=v)),
    "elastic_catenary end": ("p_WA", lambda i, v: elastic_catenary(_put([0, 0, 1.0], i, v), [1, 0, 0], 1.5, 1e4, 1.0)),
    "elastic_catenary L0": ("unstretched_length", lambda i, v: elastic_catenary([0, 0, 1], [1, 0, 0], v, 1e4, 1.0)),
    "elastic_catenary EA": ("EA", lambda i, v: elastic_catenary([0, 0, 1], [1, 0, 0], 1.5, v, 1.0)),
    "elastic_catenary w": ("weight_per_length", lambda i, v: elastic_catenary([0, 0, 1], [1, 0, 0], 1.5, 1e4, v)),
    "elastic_catenary warm": (
        "warm_start",
        lambda i, v: elastic_catenary([0, 0, 1], [1, 0, 0], 1.5, 1e4, 1.0, warm_start=_put([-1.0, 1.0], i, v)),
    ),
}

SLOW_CASES = {  # seconds a call at worst: fewer examples
    "sag_inverse_kinematics": (
        "tensions",
        lambda i, v: sag_inverse_kinematics(HEAVY, HEAVY.home_pose, _put(np.full(HEAVY.n_cables, 1e3), i, v)),
    ),
    "sag_forward_kinematics L0": (
        "unstretched_lengths",
        lambda i, v: sag_forward_kinematics(HEAVY, _put(HEAVY_L0, i, v)),
    ),
    "sag_forward_kinematics payload": (
        "payload_mass",
        lambda i, v: sag_forward_kinematics(HEAVY, HEAVY_L0, payload_mass=v),
    ),
    "sag_tension_distribution": (
        "pose",
        lambda i, v: sag_tension_distribution(HEAVY, _put(HEAVY.home_pose, i, v)[None]),
    ),
}


@pytest.mark.parametrize("case", list(CASES))
@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(index=st.integers(0, 11), value=NUMBERS)
def test_a_public_function_refuses_naming_the_argument_or_flags_honestly(case, index, value):
    argument, fn = CASES[case]
    _call(lambda: fn(index, value), argument)


@pytest.mark.parametrize("case", list(SLOW_CASES))
@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(index=st.integers(0, 11), value=EXTREMES)
def test_the_sag_functions_refuse_naming_the_argument_or_flag_honestly(case, index, value):
    argument, fn = SLOW_CASES[case]
    _call(lambda: fn(index, value), argument)


@pytest.fixture(scope="module")
def laser_data():
    poses = sample_poses(SEED, 24, np.random.default_rng(0))
    lasers = laser_rig("three", SEED)
    lengths, distances = simulate_laser_measurements(SEED, poses, lasers)
    return lasers, lengths, distances


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf, 1e300, -1e300, 1e6])
def test_calibration_refuses_a_length_or_distance_that_is_not_finite_or_absurd_naming_it(laser_data, value):
    lasers, lengths, distances = laser_data
    for argument, fn in (
        ("lengths", lambda: calibrate_laser_plane(SEED, _put(lengths, 5, value), distances, lasers)),
        ("distances", lambda: calibrate_laser_plane(SEED, lengths, _put(distances, 5, value), lasers)),
        ("lengths", lambda: calibrate_self(SEED, _put(lengths, 5, value))),
    ):
        with pytest.raises(CdprError, match=argument):
            fn()


def test_a_tiny_distance_gives_a_calibration_whose_fit_ok_is_honest(laser_data):
    lasers, lengths, distances = laser_data
    result = calibrate_laser_plane(SEED, lengths, _put(distances, 5, 1e-300), lasers, max_nfev=30)
    _honest(result)


@pytest.mark.parametrize(
    "poses, wrench",
    [(HOME, np.zeros(5)), (HOME, np.zeros((2, 6))), (np.tile(HOME, (2, 1)), np.zeros((3, 6)))],
)
def test_a_wrench_of_the_wrong_shape_is_the_projects_error_naming_it(poses, wrench):
    """It was numpy's bare broadcasting ValueError (41 of 2,500 cases in the outside test)."""
    with pytest.raises(CdprError, match=r"wrench: expected shape .*got \("):
        tension_distribution(SEED, poses, wrench)
