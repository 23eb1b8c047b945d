"""Drake LeafSystems that wrap the cdpr_drake mathematics, thinly.

| system                      | paper's Simscape block | role                                           |
|-----------------------------|------------------------|------------------------------------------------|
| InverseKinematicsSystem     | MATLAB Code (cdprIK)   | pose plan -> desired spool angles              |
| CableSpaceReference         | (cable-space variant)  | cable-length plan -> desired spool angles      |
| Winches                     | Joint Connections      | spools, elastic unilateral cables, encoders    |
| ForwardKinematicsEstimator  | (new)                  | pose from measured lengths, warm-started       |
| FaultMonitor, Supervisor    | (new)                  | fault detection; hold or lower on a fault      |
| TeleopCommand               | (new)                  | Meshcat sliders -> a feasible pose reference   |
| Gripper                     | (new)                  | the held brick, as state                       |
| CableVisualizer, CarriedBrickVisualizer | (new)      | cables, spools and the carried brick in Meshcat |
"""

from cdpr_drake.systems.bricks import Gripper, HeldBrick
from cdpr_drake.systems.estimator import ForwardKinematicsEstimator
from cdpr_drake.systems.faults import FaultMonitor, Supervisor
from cdpr_drake.systems.ik import CableSpaceReference, InverseKinematicsSystem
from cdpr_drake.systems.teleop import TeleopCommand
from cdpr_drake.systems.visualization import CableVisualizer, CarriedBrickVisualizer
from cdpr_drake.systems.winches import Winches

__all__ = [
    "CableSpaceReference",
    "CableVisualizer",
    "CarriedBrickVisualizer",
    "FaultMonitor",
    "ForwardKinematicsEstimator",
    "Gripper",
    "HeldBrick",
    "InverseKinematicsSystem",
    "Supervisor",
    "TeleopCommand",
    "Winches",
]
