"""Statics: cable tensions balancing a wrench, the workspace, payloads.

  * :mod:`~cdpr_drake.statics.tensions`: gravity and inertial wrenches, the tension distribution,
    stiffness;
  * :mod:`~cdpr_drake.statics.workspace`: wrench-feasible, capacity-margin and interference
    workspaces on a grid;
  * :mod:`~cdpr_drake.statics.payload`: a held payload's wrench and the largest one the robot carries;
  * ``_tension_kernels``, ``_workspace_kernels``: compiled inner loops (numba), private.

The names of :mod:`~cdpr_drake.statics.tensions` are re-exported here.
"""

from cdpr_drake.statics.tensions import (
    METHODS,
    TensionResult,
    gravity_wrench,
    inertial_wrench,
    inertial_wrenches,
    limit_violation,
    min_norm_tensions_for,
    stiffness_matrix,
    tension_distribution,
)

__all__ = [
    "METHODS",
    "TensionResult",
    "gravity_wrench",
    "inertial_wrench",
    "inertial_wrenches",
    "limit_violation",
    "min_norm_tensions_for",
    "stiffness_matrix",
    "tension_distribution",
]
