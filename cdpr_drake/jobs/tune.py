"""The tune job (``cdpr-drake tune``): the loop designed from the robot's model, printed and written as settings.

The settings file holds every field of the run's resolved
:class:`cdpr_drake.settings.simulation.SimulationConfig` that the design chose (the
controller, the cable step, the gains), so that ``simulate --config`` runs
exactly the loop that was checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import yaml
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common.files import write_text_atomic
from cdpr_drake.diagrams.controllers import make_cable_controller
from cdpr_drake.diagrams.loop import plan_poses
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.controllers import controller_variant
from cdpr_drake.settings.resolution import ResolvedLoop, check_poses, checked_loop
from cdpr_drake.settings.simulation import AUTO, SimulationConfig, setting_paths, with_settings


def _designed(path: str) -> bool:
    """Whether the setting at ``path`` is designed by default ("auto"); a path that names no setting is not
    (the design's check names it)."""
    return path in setting_paths() and SimulationConfig().get(path) == AUTO


@dataclass(frozen=True)
class TuneResult:
    """The designed loop and the settings written."""

    setup: ResolvedLoop
    settings: dict


def tune_job(
    robot: CableRobot, trajectory: PiecewisePolynomial, space: str, config: SimulationConfig, out: str
) -> TuneResult:
    """Designs the loop of ``config.controller`` for ``robot`` at the plan's poses and writes ``out`` (YAML).

    The cable step and the controller's own settings that take "auto" (its
    :attr:`~cdpr_drake.settings.controllers.ControllerVariant.fields`: the gains, the computed-torque
    frequency) are designed anew; the other settings are kept.
    """
    variant = controller_variant(config.controller)
    config = with_settings(config, {"time_step": AUTO, **{path: AUTO for path in variant.fields if _designed(path)}})
    setup = checked_loop(robot, config, check_poses(robot, plan_poses(robot, trajectory, space)))
    c = setup.config
    # Its Diagram built once, as a run builds it: a builder that fails, or a plan of a space it does not
    # follow, is refused here rather than by the first simulate of the file.
    make_cable_controller(robot, c, space, corrected=c.nominal_cable_model == "catenary")
    settings: dict = {"controller": c.controller, "control_period": c.control_period, "time_step": c.time_step}
    settings.update(variant.gains_of(c))
    text = f"# cdpr-drake tune: the {c.controller} loop of '{robot.name}', designed from its model\n" + yaml.safe_dump(
        settings, sort_keys=False, default_flow_style=None
    )
    write_text_atomic(out, text)
    return TuneResult(setup, settings)


def tune_summary(result: TuneResult, robot: CableRobot, out: str) -> str:
    """The lines ``cdpr-drake tune`` prints."""
    s = result.setup
    c = s.config
    lines = [
        f"'{robot.name}': {c.controller} loop, control period {c.control_period * 1e3:g} ms, cable step "
        f"{c.number('time_step') * 1e3:.3g} ms (largest stable {s.stable_step * 1e3:.3g} ms)"
    ]
    describe = controller_variant(c.controller).describe
    lines += describe(c, s.design) if describe is not None else []
    for report in s.reports:
        lines.append("  " + report.describe())
    verdict = "met" if s.met else "NOT met at every pose (see the modes above)"
    lines.append("  targets (platform modes damped >= 0.2, others >= 0.05, gain margin >= 2): " + verdict)
    lines.append(f"  wrote {out}")
    return "\n".join(lines)
