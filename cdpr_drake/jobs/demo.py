"""The demo job (``cdpr-drake demo``, ``make demo``): the main job on the built-in defaults.

It describes the seed robot (:func:`cdpr_drake.jobs.info.robot_summary`) and builds the default house
(examples/plan_house.yaml) with it: the build job's plan, check, simulation and files
(:func:`cdpr_drake.jobs.build.build_command`).
"""

from __future__ import annotations

from collections.abc import Callable

from cdpr_drake.jobs.build import build_command
from cdpr_drake.jobs.info import robot_summary
from cdpr_drake.model.robot import CableRobot


def demo_job(
    robot: CableRobot, out: str, *, announce: Callable[[str], None], progress: Callable[..., None] | None = None
) -> dict:
    """Announces ``robot``'s summary, then builds the default house into ``out``; the build report."""
    announce(robot_summary(robot) + "\n")
    return build_command(robot, None, None, None, out, announce=announce, progress=progress)


__all__ = ["demo_job"]
