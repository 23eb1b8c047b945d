"""Winches: the paper's Joint Connections, spools paying out elastic cables to the platform, with encoders."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from cdpr_drake.cables.winch_law import (
    PLATFORM_STATE_SIZE,
    WinchModel,
    cable_tensions,
    cable_tensions_catenary,
    encoder_sample,
    latch_torque,
    winch_step,
    winch_step_catenary,
)
from cdpr_drake.settings.fault_schedule import FaultSchedule


class Winches(LeafSystem):
    """n winches, their cables and their encoders, stepped together every ``time_step`` seconds.

    Each step (at t_k, from the state at t_k) evaluates every cable once
    (:func:`cdpr_drake.cables.winch_law.cable_tensions`), keeps the tensions and
    their force on the platform for the plant to integrate over the step, and
    steps the spools by semi-implicit Euler under the motor torques. Every
    ``control_period`` the motor drivers latch the commanded torque (clipped to
    the winch's limit) and the encoders sample the spool angles: quantised to
    2 pi / ``encoder_counts`` (0: exact), with the speed from the count
    difference through a first-order filter of cutoff ``filter_hz``.

    Args:
        model: the cables and spools (the "real" plant's: EA, friction).
        torque_limit: (n,) the winches' torque limits (N m).
        time_step: the cable step h (s); ``control_period`` must be a multiple of it.
        control_period: torque latch and encoder sample period (s).
        encoder_counts, filter_hz: the encoders.
        theta0: (n,) the spools' default angles (rad), at rest.
        x_P0: (13,) the platform's default state, for the default tensions.
        faults: injected faults (cable breaks, lowered torque limits, encoder
            slips and noise), each from its time on.
        noise_rms: encoder noise (rad RMS) on every sample; with it, or an
            encoder_noise fault, the ``encoder_noise`` input port exists.
        ea_uncertainty: with it > 0 the ``ea_draw`` input port exists and each cable's
            EA is the model's times max(0.1, 1 + ea_uncertainty z_i) (:meth:`model_in`).
        default_torque: (n,) the torques (N m) the drivers apply while ``spool_torque`` is unconnected (default:
            none, the input must be connected or fixed).
        catenary: the cables are elastic catenaries of the model's weight per metre
            (:func:`cdpr_drake.cables.winch_law.cable_tensions_catenary`), each warm-started
            from its previous step (the ``catenary_state`` group); else straight.

    Input ports:
        plant_state (13): the platform's [q_WP; p_WPo; w_WP; v_WPo] (see cable_model).
        spool_torque (n): commanded motor torques (N m); may stay unconnected with ``default_torque``.
        encoder_noise (n): standard normal samples (only with noise, see above).
        ea_draw (n): standard normal samples, constant over a run (only with ea_uncertainty).
    Output ports (all state, held over a step):
        generalized_force (6): the cables' force on the platform [tau_Po_W; f_Po_W] (N m, N).
        cable_tensions (n): tensions at the step's start (N), exactly 0 when slack; with catenaries,
            at the winch (frame) end.
        spool_state (2n): true [theta; theta_dot] (rad, rad/s).
        spool_torques (n): the latched, limited motor torques (N m).
        measured_spool_state (2n): the encoders' [theta; theta_dot].
        cable_lengths (n): the encoders' unstretched lengths L_ref - rho theta (m), computed from
            measured_spool_state (not state: only the estimator reads it, ten times less often).
    State: one discrete group per output above but cable_lengths, with the output's name; with
        catenaries also ``catenary_state`` (2n): each cable's (H, V) (N), interleaved.
    """

    def __init__(
        self,
        model: WinchModel,
        torque_limit: np.ndarray,
        time_step: float,
        control_period: float,
        encoder_counts: int,
        filter_hz: float,
        theta0: np.ndarray,
        x_P0: np.ndarray,
        faults: FaultSchedule | None = None,
        noise_rms: float = 0.0,
        ea_uncertainty: float = 0.0,
        catenary: bool = False,
        default_torque: np.ndarray | None = None,
    ) -> None:
        super().__init__()
        n = model.n
        self._default_torque = None if default_torque is None else np.asarray(default_torque, float)
        self._model = model
        self._h = float(time_step)
        self._every = int(round(control_period / time_step))
        self._q = 2 * math.pi / encoder_counts if encoder_counts else 0.0
        self._alpha = math.exp(-2 * math.pi * filter_hz * control_period)
        self._gain = (1 - self._alpha) / control_period
        f = faults or FaultSchedule(())
        self._break_times = f.times("cable_break", n)
        self._limit = np.asarray(torque_limit, float).copy()
        self._limit_times = f.times("winch_saturation", n)
        self._lowered_limit = np.minimum(self._limit, f.values("winch_saturation", n, np.inf))
        self._slip_times, self._slip = f.times("encoder_slip", n), f.values("encoder_slip", n, 0.0)
        self._noise_times, self._noise_std = f.times("encoder_noise", n), f.values("encoder_noise", n, 0.0)
        self._noise_rms = float(noise_rms)
        self._has_faults = faults is not None and len(faults.faults) > 0
        self._ones, self._no_offset = np.ones(n), np.zeros(n)

        self._state_port = self.DeclareVectorInputPort("plant_state", PLATFORM_STATE_SIZE)
        self._torque_port = self.DeclareVectorInputPort("spool_torque", n)
        self._noisy = self._noise_rms > 0 or bool(np.any(self._noise_std > 0))
        self._noise_port = self.DeclareVectorInputPort("encoder_noise", n) if self._noisy else None
        self._ea_uncertainty = float(ea_uncertainty)
        self._ea_port = self.DeclareVectorInputPort("ea_draw", n) if self._ea_uncertainty > 0 else None
        # The step needs the time only for faults, noise or a latch every few cable steps.
        self._timed = self._has_faults or self._every > 1 or self._noise_port is not None

        theta0 = np.asarray(theta0, float)
        spools0 = np.r_[theta0, np.zeros(n)]
        encoders0 = np.zeros(2 * n)
        encoder_sample(theta0, np.zeros(n), self._q, 0.0, 0.0, np.r_[theta0, np.zeros(n)], encoders0)
        tensions0, force0 = np.empty(n), np.empty(6)
        self._catenary = bool(catenary)
        HV0 = np.full((n, 2), -1.0)
        if self._catenary:
            cable_tensions_catenary(model, np.asarray(x_P0, float), spools0, np.ones(n), HV0, tensions0, force0)
        else:
            cable_tensions(model, np.asarray(x_P0, float), spools0, np.ones(n), tensions0, force0)
        self._groups = {}
        if self._catenary:
            self._groups["catenary_state"] = self.DeclareDiscreteState(HV0.ravel())
        for name, value in (
            ("generalized_force", force0),
            ("cable_tensions", tensions0),
            ("spool_state", spools0),
            ("spool_torques", model.rho * tensions0),
            ("measured_spool_state", encoders0),
        ):
            index = self.DeclareDiscreteState(value)
            self._groups[name] = index
            self.DeclareStateOutputPort(name, index)
        g = self._groups
        self.DeclareVectorOutputPort(
            "cable_lengths",
            n,
            self._calc_lengths,
            prerequisites_of_calc={self.discrete_state_ticket(g["measured_spool_state"])},
        )
        self._i_spools, self._i_torques = g["spool_state"], g["spool_torques"]
        self._i_catenary = g.get("catenary_state")
        self._i_encoders, self._i_tensions, self._i_force = (
            g["measured_spool_state"],
            g["cable_tensions"],
            g["generalized_force"],
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)

    @property
    def model(self) -> WinchModel:
        return self._model

    @property
    def break_times(self) -> np.ndarray:
        """(n,) when each cable breaks (inf: never)."""
        return self._break_times

    def model_in(self, root_context) -> WinchModel:
        """The cables and spools this run simulates: the model, its EA scaled by the run's draw if any."""
        return self._model_for(self.GetMyContextFromRoot(root_context))

    def _model_for(self, context) -> WinchModel:
        if self._ea_port is None:
            return self._model
        factor = np.maximum(0.1, 1.0 + self._ea_uncertainty * self._ea_port.Eval(context))
        return self._model._replace(EA=np.ascontiguousarray(self._model.EA * factor))

    def state_index(self, name: str):
        """The DiscreteStateIndex of the group ``name`` (an output port's name)."""
        return self._groups[name]

    def _update(self, context, discrete_state) -> None:
        # The hot path (every cable step): the groups are updated in place (discrete_state starts
        # as a copy of the state), by compiled kernels, with as few calls into Drake as possible.
        t = context.get_time() if self._timed else 0.0
        spools = discrete_state.get_mutable_value(self._i_spools)
        torques = discrete_state.get_mutable_value(self._i_torques)
        if self._every == 1 or round(t / self._h) % self._every == 0:
            # The drivers latch the command; the encoders read theta_k.
            limit = self._limit
            offset = self._no_offset
            if self._has_faults:
                limit = np.where(t >= self._limit_times, self._lowered_limit, limit)
                offset = np.where(t >= self._slip_times, self._slip, 0.0)
            if self._noise_port is not None:
                std = self._noise_rms + np.where(t >= self._noise_times, self._noise_std, 0.0)
                offset = offset + std * self._noise_port.Eval(context)
            port = self._torque_port
            held = self._default_torque is not None and not port.HasValue(context)
            latch_torque(self._default_torque if held else port.Eval(context), limit, torques)
            encoders = discrete_state.get_mutable_value(self._i_encoders)
            encoder_sample(spools, offset, self._q, self._alpha, self._gain, encoders, encoders)
        intact = (t < self._break_times).astype(float) if self._has_faults else self._ones
        tensions = discrete_state.get_mutable_value(self._i_tensions)
        force = discrete_state.get_mutable_value(self._i_force)
        m = self._model if self._ea_port is None else self._model_for(context)
        if self._catenary:
            HV = discrete_state.get_mutable_value(self._i_catenary).reshape(-1, 2)
            winch_step_catenary(
                m, self._state_port.Eval(context), spools, torques, intact, HV, self._h, tensions, force
            )
        else:
            winch_step(m, self._state_port.Eval(context), spools, torques, intact, self._h, tensions, force)

    def _calc_lengths(self, context, output) -> None:
        theta = context.get_discrete_state(self._groups["measured_spool_state"]).get_value()[: self._model.n]
        output.SetFromVector(self._model.L_ref - self._model.rho * theta)
