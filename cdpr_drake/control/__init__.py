"""The cable-control laws and their design from the robot's model (no Diagram).

* :mod:`~cdpr_drake.control.design`: the linearised plant, the sampled loop, the PID gains and the
  cable step designed from the robot;
* :mod:`~cdpr_drake.control.computed_torque`: task-space computed-torque control.
"""
