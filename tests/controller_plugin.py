"""A controller from outside the package, as a user writes one: a PD on the spool angles (the PID without its
integral), registered by its import path ``controller_plugin:SPOOL_PD`` (tests/ on the Python path).

Nothing in cdpr_drake names it: the settings, ``simulate --controller``, ``tune`` and a sweep find it by
that path. tests/test_controllers.py runs it through each.
"""

from __future__ import annotations

import numpy as np

from cdpr_drake.control.design import PidGains, check_loop
from cdpr_drake.diagrams.controllers import make_pid_controller
from cdpr_drake.settings.controllers import ControllerDesign, ControllerVariant, design_pid_loop


def design(robot, config, poses, tensions) -> ControllerDesign:
    """The PID's designed kp and kd, no integral; the loop checked with those gains."""
    pid = design_pid_loop(robot, config, poses, tensions)
    config = pid.config.replace(pid={"ki": tuple(0.0 for _ in range(robot.n_cables))})
    gains = PidGains(np.asarray(config.pid.kp), np.zeros(robot.n_cables), np.asarray(config.pid.kd)).loop()
    return ControllerDesign(config, gains, tuple(check_loop(robot, config, gains, poses, tensions)), pid.design)


def build(robot, config, space, corrected, theta0):
    """The paper's IK and the discrete PID with ki = 0: a PD plus the feed-forward."""
    return make_pid_controller(robot, config, space, corrected, theta0)


SPOOL_PD = ControllerVariant(
    name="spool_pd",
    summary="a PD on the spool angles with the feed-forward (a user's controller)",
    fields=("pid.kp", "pid.kd"),
    design=design,
    builder=build,
    describe=lambda config, design: [f"  kp {np.min(config.pid.kp):.4g} .. {np.max(config.pid.kp):.4g}, no integral"],
)
