"""Winches: the paper's Joint Connections, spools paying out elastic cables to the platform, with encoders."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from cdpr_drake.cables.laws import PLANT_CABLE_LAWS, WinchStateLayout
from cdpr_drake.cables.winch_law import PLATFORM_STATE_SIZE, WinchModel, encoder_sample, pack
from cdpr_drake.settings.fault_schedule import FaultSchedule


class Winches(LeafSystem):
    """n winches, their cables and their encoders, stepped together every ``time_step`` seconds.

    Each step (at t_k, from the state at t_k) evaluates every cable once with the plant's cable law
    (:data:`cdpr_drake.cables.laws.PLANT_CABLE_LAWS`), keeps the tensions and their force on the
    platform for the plant to integrate over the step, and steps the spools by semi-implicit Euler
    under the motor torques. Every ``control_period`` the motor drivers latch the commanded torque
    (clipped to the winch's limit) and the encoders sample the spool angles: quantised to
    2 pi / ``encoder_counts`` (0: exact), with the speed from the count difference through a
    first-order filter of cutoff ``filter_hz``. The whole step is one compiled call
    (:func:`cdpr_drake.cables.laws.tick_straight`) on the one state vector, updated in place.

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
        cable_model: the plant's cable law, a name of :data:`cdpr_drake.cables.laws.PLANT_CABLE_LAWS`
            ("catenary": elastic catenaries of the model's weight per metre, each warm-started from its
            previous step).
        default_torque: (n,) the torques (N m) the drivers apply while ``spool_torque`` is unconnected (default:
            none, the input must be connected or fixed).

    Input ports:
        plant_state (13): the platform's [q_WP; p_WPo; w_WP; v_WPo] (see :mod:`cdpr_drake.cables.winch_law`).
        spool_torque (n): commanded motor torques (N m); may stay unconnected with ``default_torque``.
        encoder_noise (n): standard normal samples (only with noise, see above).
        ea_draw (n): standard normal samples, constant over a run (only with ea_uncertainty).
    Output port ``winch_state`` (the state, held over a step), laid out by :attr:`layout`
    (:class:`cdpr_drake.cables.laws.WinchStateLayout`; :meth:`part` cuts one part out):
        spool_state (2n): true [theta; theta_dot] (rad, rad/s).
        spool_torques (n): the latched, limited motor torques (N m).
        measured_spool_state (2n): the encoders' [theta; theta_dot].
        cable_tensions (n): tensions at the step's start (N), exactly 0 when slack; with catenaries,
            at the winch (frame) end.
        generalized_force (6): the cables' force on the platform [tau_Po_W; f_Po_W] (N m, N).
        law_state: the cable law's own state (the catenaries' (H, V), interleaved; empty when straight).
    The station (:func:`cdpr_drake.diagrams.station.make_station`) cuts these into its named outputs with a
    Drake ``Demultiplexer``, so that neither the plant nor a logger ever calls back into Python.
    """

    def __init__(
        self,
        model: WinchModel,
        *,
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
        cable_model: str = "straight",
        default_torque: np.ndarray | None = None,
    ) -> None:
        super().__init__()
        n = model.n
        self._law = PLANT_CABLE_LAWS[cable_model]
        self.layout = WinchStateLayout(n, self._law.extra)
        self._default_torque = None if default_torque is None else np.asarray(default_torque, float)
        self._model = model
        self._P = pack(model)
        self._h = float(time_step)
        self._every = int(round(control_period / time_step))
        q = 2 * math.pi / encoder_counts if encoder_counts else 0.0
        alpha = math.exp(-2 * math.pi * filter_hz * control_period)
        self._c = np.array([self._h, q, alpha, (1 - alpha) / control_period, model.omega_eps])
        f = faults or FaultSchedule(())
        self._break_times = f.times("cable_break", n)
        limit = np.asarray(torque_limit, float)
        self._limit_times = f.times("winch_saturation", n)
        self._lowered_limit = np.minimum(limit, f.values("winch_saturation", n, np.inf))
        self._slip_times, self._slip = f.times("encoder_slip", n), f.values("encoder_slip", n, 0.0)
        self._noise_times, self._noise_std = f.times("encoder_noise", n), f.values("encoder_noise", n, 0.0)
        self._noise_rms = float(noise_rms)
        self._has_faults = faults is not None and len(faults.faults) > 0
        # The tick's drive rows (cdpr_drake.cables.laws.DRIVE_ROWS) while nothing varies them.
        self._drive = np.ascontiguousarray(np.vstack([limit, np.zeros(n), np.ones(n), np.ones(n)]))
        self._no_command = np.zeros(n)

        self._state_port = self.DeclareVectorInputPort("plant_state", PLATFORM_STATE_SIZE)
        self._torque_port = self.DeclareVectorInputPort("spool_torque", n)
        self._noisy = self._noise_rms > 0 or bool(np.any(self._noise_std > 0))
        self._noise_port = self.DeclareVectorInputPort("encoder_noise", n) if self._noisy else None
        self._ea_uncertainty = float(ea_uncertainty)
        self._ea_port = self.DeclareVectorInputPort("ea_draw", n) if self._ea_uncertainty > 0 else None
        # The step needs the time only for faults, noise or a latch every few cable steps.
        self._timed = self._has_faults or self._every > 1 or self._noise_port is not None
        # Only faults and draws change the drive rows from step to step.
        self._varied = self._timed or self._ea_port is not None

        theta0 = np.asarray(theta0, float)
        spools0 = np.r_[theta0, np.zeros(n)]
        encoders0 = np.zeros(2 * n)
        encoder_sample(theta0, np.zeros(n), q, 0.0, 0.0, np.r_[theta0, np.zeros(n)], encoders0)
        extra0 = self._law.initial_extra(n)
        tensions0, force0, _ = self._law.tensions(model, np.asarray(x_P0, float), spools0, np.ones(n), extra0)
        z0 = np.r_[spools0, model.rho * tensions0, encoders0, tensions0, force0, extra0]
        self._index = self.DeclareDiscreteState(z0)
        self.DeclareStateOutputPort("winch_state", self._index)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)

    @property
    def model(self) -> WinchModel:
        return self._model

    @property
    def cable_model(self) -> str:
        """The plant's cable law's name."""
        return self._law.name

    @property
    def break_times(self) -> np.ndarray:
        """(n,) when each cable breaks (inf: never)."""
        return self._break_times

    @property
    def state_group(self):
        """The DiscreteStateIndex of the winch state (one group; :meth:`part` cuts it)."""
        return self._index

    def part(self, name: str, z: np.ndarray) -> np.ndarray:
        """The part ``name`` of a winch state z (see the class docstring), a view."""
        return np.asarray(z)[self.layout.parts[name]]

    def model_in(self, root_context) -> WinchModel:
        """The cables and spools this run simulates: the model, its EA scaled by the run's draw if any."""
        context = self.GetMyContextFromRoot(root_context)
        return self._model._replace(EA=np.ascontiguousarray(self._model.EA * self._ea_scale(context)))

    def _ea_scale(self, context) -> np.ndarray:
        if self._ea_port is None:
            return np.ones(self._model.n)
        return np.maximum(0.1, 1.0 + self._ea_uncertainty * self._ea_port.Eval(context))

    def _drive_at(self, context, t: float) -> np.ndarray:
        """The drive rows at time t: faults from their times on, the encoder noise, the EA draw."""
        if not self._has_faults:
            limit, offset, intact = self._drive[0], np.zeros(self._model.n), self._drive[2]
        else:
            limit = np.where(t >= self._limit_times, self._lowered_limit, self._drive[0])
            offset = np.where(t >= self._slip_times, self._slip, 0.0)
            intact = (t < self._break_times).astype(float)
        if self._noise_port is not None:
            std = self._noise_rms + np.where(t >= self._noise_times, self._noise_std, 0.0)
            offset = offset + std * self._noise_port.Eval(context)
        return np.ascontiguousarray(np.vstack([limit, offset, intact, self._ea_scale(context)]))

    def _update(self, context, discrete_state) -> None:
        # The hot path (every cable step): one state vector updated in place (discrete_state starts as a copy
        # of the state) by one compiled call; each input read once, the command only when the drivers latch.
        latch, t = True, 0.0
        if self._timed:
            t = context.get_time()
            latch = self._every == 1 or round(t / self._h) % self._every == 0
        drive = self._drive_at(context, t) if self._varied else self._drive
        command = self._no_command
        if latch:
            try:
                command = self._torque_port.Eval(context)
            except RuntimeError:  # unconnected, nothing fixed: the drivers hold the default torques
                if self._default_torque is None or self._torque_port.HasValue(context):
                    raise  # (a connected source that failed raises its own error again here)
                command = self._default_torque
        z = discrete_state.get_mutable_value()
        self._law.tick(self._P, self._c, drive, self._state_port.Eval(context), command, latch, z)
