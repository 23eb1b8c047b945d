"""Simulation settings: control loop, realism of the plant, integrator and logging.

A plain dataclass (YAML-loadable through :func:`config_from_dict`); SI units.
The defaults are the "realistic" robot of docs/simulation.md: the controller
uses the nominal model while the plant's cables are 10% stiffer, its spools
have Coulomb friction and its encoders count 4096 per spool turn.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from cdpr_drake.errors import CdprError

INTEGRATORS = ("semi_explicit_euler", "runge_kutta2", "runge_kutta3", "runge_kutta5", "implicit_euler")


class ConfigError(CdprError, ValueError):
    """A simulation setting is invalid."""


@dataclass(frozen=True)
class SimulationConfig:
    """Settings of one simulation.

    Attributes:
        control_period: the controller's sample period (s); its output is held (ZOH).
        integrator: Drake integration scheme (see :data:`INTEGRATORS`).
        time_step: the integrator's (maximum) step (s).
        accuracy: target accuracy of error-controlled integrators.
        kp, ki, kd: spool-angle PID gains (N m/rad, N m/(rad s), N m s/rad).
        feedforward: add the planned tension, inertia and friction torques.
        tension_margin: the feed-forward plans tensions within [f_min + margin,
            f_max - margin] (N), leaving room for the loop's tension errors.
        ea_error: the plant's cable stiffness is (1 + ea_error) times the controller's.
        coulomb_friction: the plant's spools have Coulomb friction.
        encoder_counts: encoder counts per spool turn (0: exact angles).
        velocity_filter_hz: cutoff of the first-order filter on encoder velocity.
        log_period: period of the signal loggers (s).
        estimator_period: period of the forward-kinematics estimator (s).
        visual_fps: frames per second of the Meshcat drawing and recording.
    """

    control_period: float = 1e-3
    integrator: str = "semi_explicit_euler"
    time_step: float = 1e-3
    accuracy: float = 1e-4
    kp: float = 0.5
    ki: float = 5.0
    kd: float = 0.002
    feedforward: bool = True
    tension_margin: float = 0.0
    ea_error: float = 0.10
    coulomb_friction: bool = True
    encoder_counts: int = 4096
    velocity_filter_hz: float = 400.0
    log_period: float = 2e-3
    estimator_period: float = 1e-2
    visual_fps: float = 30.0

    def __post_init__(self) -> None:
        for name in (
            "control_period",
            "time_step",
            "accuracy",
            "log_period",
            "estimator_period",
            "visual_fps",
            "velocity_filter_hz",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and value < float("inf")):
                raise ConfigError(f"{name}: must be a positive number, got {value!r}")
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value >= 0 and value < float("inf")):
                raise ConfigError(f"{name}: must be a non-negative number, got {value!r}")
        if not (isinstance(self.tension_margin, int | float) and 0 <= self.tension_margin < float("inf")):
            raise ConfigError(f"tension_margin: must be a non-negative number of newtons, got {self.tension_margin!r}")
        if self.integrator not in INTEGRATORS:
            raise ConfigError(f"integrator: unknown {self.integrator!r}; choose one of {', '.join(INTEGRATORS)}")
        if not -0.9 < self.ea_error < 10:
            raise ConfigError(f"ea_error: expected a fraction in (-0.9, 10), got {self.ea_error}")
        if not isinstance(self.encoder_counts, int) or self.encoder_counts < 0:
            raise ConfigError(f"encoder_counts: expected a non-negative integer, got {self.encoder_counts!r}")

    def replace(self, **changes) -> SimulationConfig:
        return dataclasses.replace(self, **changes)

    @staticmethod
    def ideal() -> SimulationConfig:
        """The exact model: no friction, no stiffness error, exact encoders."""
        return SimulationConfig(ea_error=0.0, coulomb_friction=False, encoder_counts=0)


def config_from_dict(data: dict, source: str = "config") -> SimulationConfig:
    """A config from a mapping; unknown keys are an error naming ``source``."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of simulation settings")
    known = {f.name for f in dataclasses.fields(SimulationConfig)}
    unknown = sorted(str(k) for k in set(data) - known)
    if unknown:
        raise ConfigError(f"{source}: field '{unknown[0]}': unknown setting")
    return SimulationConfig(**data)
