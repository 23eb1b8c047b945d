"""The gripper of a build: which brick it holds, and where in the platform frame, as Context state.

The held brick changes at pick and release events between simulation steps
(:func:`cdpr_drake.diagrams.construction.simulate_build` calls :meth:`Gripper.hold`
and :meth:`Gripper.release` on the root context); the dynamics of a carried
brick are the platform's spatial inertia, set in the plant's context.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem


@dataclass(frozen=True)
class HeldBrick:
    """The held brick: its size (3,) (m) and pose X_PB in the platform frame; size None: nothing held."""

    size: np.ndarray | None = None
    X_PB: RigidTransform | None = None


def brick_path(layer: int, index: int) -> str:
    """Where a laid brick is drawn in Meshcat: layers counted from 1, as in bricks.csv."""
    return f"/build/bricks/layer{layer + 1}/{index:03d}"


class Gripper(LeafSystem):
    """The gripper's attachment, as abstract state (default: empty).

    Output port:
        held_brick (abstract :class:`HeldBrick`).
    """

    def __init__(self) -> None:
        super().__init__()
        self._index = self.DeclareAbstractState(AbstractValue.Make(HeldBrick()))
        self.DeclareStateOutputPort("held_brick", self._index)

    def hold(self, root_context, size: np.ndarray, X_PB: RigidTransform) -> None:
        """Closes the gripper on a brick of ``size`` (3,) at X_PB (between simulation steps)."""
        context = self.GetMyMutableContextFromRoot(root_context)
        context.SetAbstractState(self._index, HeldBrick(np.asarray(size, float).copy(), X_PB))

    def release(self, root_context) -> None:
        """Opens the gripper (between simulation steps)."""
        self.GetMyMutableContextFromRoot(root_context).SetAbstractState(self._index, HeldBrick())

    def held(self, root_context) -> HeldBrick:
        return self.GetMyContextFromRoot(root_context).get_abstract_state(self._index).get_value()
