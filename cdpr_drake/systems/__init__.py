"""Drake LeafSystems that wrap the cdpr_drake mathematics, thinly.

| system                      | paper's Simscape block | role                                      |
|-----------------------------|------------------------|-------------------------------------------|
| InverseKinematicsSystem     | MATLAB Code (cdprIK)   | pose plan -> cable lengths, spool angles  |
| CableSpaceReference         | (cable-space variant)  | cable-length plan -> spool angles         |
| CableForceSystem            | Joint Connections      | elastic unilateral cables, spool torques  |
| SpoolEncoder                | (sensors)              | quantised spool angles, filtered speed    |
| ForwardKinematicsEstimator  | (new)                  | pose from measured lengths, warm-started  |
| CableVisualizer             | (new)                  | cables in Meshcat, coloured by tension    |
"""

from cdpr_drake.systems.cable_forces import CableForceSystem
from cdpr_drake.systems.encoder import SpoolEncoder
from cdpr_drake.systems.estimator import ForwardKinematicsEstimator
from cdpr_drake.systems.ik import CableSpaceReference, InverseKinematicsSystem
from cdpr_drake.systems.visualization import CableVisualizer

__all__ = [
    "CableForceSystem",
    "CableSpaceReference",
    "CableVisualizer",
    "ForwardKinematicsEstimator",
    "InverseKinematicsSystem",
    "SpoolEncoder",
]
