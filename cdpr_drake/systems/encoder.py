"""SpoolEncoder: sampled, quantised spool angles and a filtered speed estimate."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake._kernels import encoder_update


class SpoolEncoder(LeafSystem):
    """Incremental encoders on the n spools, read every ``period`` seconds.

    Each sample quantises theta to 2 pi / counts (counts = 0: exact), and
    estimates the speed by the backward difference of the counts through a
    first-order low-pass filter of cutoff ``filter_hz``. ``offset`` (n,) is added
    to the reading (an encoder slip, for fault injection).

    Input port:
        plant_state: the MultibodyPlant's [q; v]; theta_i is q[7 + i].
    Output ports:
        spool_state (2n): measured [theta; theta_dot] (rad, rad/s), held between samples.
        cable_lengths (n): unstretched lengths L_ref - rho theta from the counts (m).
    """

    def __init__(
        self, n: int, counts: int, period: float, filter_hz: float, L_ref: np.ndarray, rho: np.ndarray
    ) -> None:
        super().__init__()
        self._n = n
        self._q = 2 * math.pi / counts if counts else 0.0
        self._period = period
        self._alpha = math.exp(-2 * math.pi * filter_hz * period)
        self._L_ref = np.asarray(L_ref, float)
        self._rho = np.asarray(rho, float)
        self.offset = np.zeros(n)
        # Fault injection: a slip adds its offset from its time on; noise adds Gaussian jitter.
        self.slip_times = np.full(n, np.inf)
        self.slip_offsets = np.zeros(n)
        self.noise_times = np.full(n, np.inf)
        self.noise_std = np.zeros(n)
        self._rng = np.random.default_rng(0)
        self._gain = (1 - self._alpha) / period
        self._state_port = self.DeclareVectorInputPort("plant_state", 2 * (6 + n) + 1)
        self._state_index = self.DeclareDiscreteState(2 * n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("spool_state", self._state_index)
        self.DeclareVectorOutputPort("cable_lengths", n, self._calc_lengths, prerequisites_of_calc={self.xd_ticket()})

    def quantise(self, theta: np.ndarray) -> np.ndarray:
        theta = np.asarray(theta, float) + self.offset
        return np.round(theta / self._q) * self._q if self._q else theta.copy()

    def initial_state(self, theta0: np.ndarray) -> np.ndarray:
        """The discrete state for spools at rest at theta0."""
        return np.r_[self.quantise(theta0), np.zeros(self._n)]

    def _update(self, context, discrete_state) -> None:
        offset = self.offset
        t = context.get_time()
        if t >= self.slip_times.min() or t >= self.noise_times.min():
            offset = offset + np.where(t >= self.slip_times, self.slip_offsets, 0.0)
            offset = offset + np.where(t >= self.noise_times, self._rng.normal(0.0, 1.0, self._n) * self.noise_std, 0.0)
        encoder_update(
            self._state_port.Eval(context),
            context.get_discrete_state(self._state_index).get_value(),
            offset,
            self._q,
            self._alpha,
            self._gain,
            discrete_state.get_mutable_vector(self._state_index).get_mutable_value(),
        )

    def _calc_lengths(self, context, output: BasicVector) -> None:
        theta = context.get_discrete_state(self._state_index).get_value()[: self._n]
        output.SetFromVector(self._L_ref - self._rho * theta)
