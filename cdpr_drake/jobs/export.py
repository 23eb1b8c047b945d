"""The export job (``cdpr-drake export``): the robot as an SDFormat model for Drake's ``Parser``."""

from __future__ import annotations

from cdpr_drake.common.files import check_output_file, write_text_atomic
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.model.sdformat import robot_to_sdformat


def export_job(robot: CableRobot, out: str) -> str:
    """Writes ``robot``'s frame, platform and spools as SDFormat to ``out`` (atomically); the line to print.

    The cables are not in the model: they are :class:`cdpr_drake.systems.Winches`, applying their forces
    to the plant's platform.
    """
    check_output_file(out)
    write_text_atomic(out, robot_to_sdformat(robot))
    return (
        f"wrote {out}: frame, platform and {robot.n_cables} spools of '{robot.name}' as SDFormat "
        "(load with pydrake.multibody.parsing.Parser; the cables are cdpr_drake.systems.Winches)"
    )


__all__ = ["export_job"]
