"""CableForceSystem: every cable's tension and its pull on the platform and spool, in one callback."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake.cable_model import CableParameters, cable_forces


class CableForceSystem(LeafSystem):
    """Elastic unilateral cables (see :mod:`cdpr_drake.cable_model`), vectorised over all cables.

    Input port:
        plant_state (7 + n + 6 + n): the MultibodyPlant's [q; v].
    Output ports:
        generalized_force (6 + n): for the plant's applied_generalized_force port.
        tensions (n): cable tensions (N); exactly 0 when slack.
    """

    def __init__(self, params: CableParameters, break_times: np.ndarray | None = None) -> None:
        super().__init__()
        self._params = params
        # A cable breaks at its time (fault injection): its tension is 0 from then on.
        self._break_times = None if break_times is None or np.all(np.isinf(break_times)) else np.asarray(break_times)
        self._intact = params.intact.copy()
        n = params.U.shape[0]
        self._n = n
        self._state_port = self.DeclareVectorInputPort("plant_state", 2 * (6 + n) + 1)
        self._force_port = self.DeclareVectorOutputPort("generalized_force", 6 + n, self._calc_force)
        self._tension_port = self.DeclareVectorOutputPort("tensions", n, self._calc_tensions)
        self._tensions = np.empty(n)
        self._gen = np.empty(6 + n)
        p = params
        self._args = (p.U, p.S, p.radii, p.axes, p.L_ref, p.rho, p.EA, p.damping, p.coulomb, p.omega_eps, self._intact)

    @property
    def params(self) -> CableParameters:
        return self._params

    @property
    def break_times(self) -> np.ndarray | None:
        return self._break_times

    def _evaluate(self, context) -> None:
        if self._break_times is not None:
            self._intact[:] = context.get_time() < self._break_times
        x = self._state_port.Eval(context)
        cable_forces(x, *self._args, self._tensions, self._gen)

    def _calc_force(self, context, output: BasicVector) -> None:
        self._evaluate(context)
        output.SetFromVector(self._gen)

    def _calc_tensions(self, context, output: BasicVector) -> None:
        self._evaluate(context)
        output.SetFromVector(self._tensions)
