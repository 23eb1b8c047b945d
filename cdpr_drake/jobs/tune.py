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

from cdpr_drake.common.errors import CdprError
from cdpr_drake.common.files import write_text_atomic
from cdpr_drake.diagrams.controllers import make_cable_controller
from cdpr_drake.diagrams.loop import plan_poses
from cdpr_drake.jobs.simulate import rate_note
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.controllers import controller_variant
from cdpr_drake.settings.resolution import ResolvedLoop, check_poses, checked_loop, resolve_loop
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
    faster: ResolvedLoop | None = None
    """With a control period given and its targets missed: the loop ``control_period: auto`` would choose
    (None when that is no better, or the period was auto)."""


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
    poses = check_poses(robot, plan_poses(robot, trajectory, space))
    setup = checked_loop(robot, config, poses)
    faster = None
    if not setup.met and not setup.rates:  # the user's period misses the targets: would a faster one meet them?
        try:
            candidate = resolve_loop(robot, config.replace(control_period=AUTO), poses)
        except CdprError:
            candidate = None
        if candidate is not None and candidate.met:
            faster = candidate
    c = setup.config
    # Its Diagram built once, as a run builds it: a builder that fails, or a plan of a space it does not
    # follow, is refused here rather than by the first simulate of the file.
    make_cable_controller(robot, c, space, corrected=c.nominal_cable_model == "catenary")
    settings: dict = {
        "controller": c.controller,
        "control_period": c.number("control_period"),
        "time_step": c.time_step,
    }
    settings.update(variant.gains_of(c))
    text = f"# cdpr-drake tune: the {c.controller} loop of '{robot.name}', designed from its model\n" + yaml.safe_dump(
        settings, sort_keys=False, default_flow_style=None
    )
    write_text_atomic(out, text)
    return TuneResult(setup, settings, faster)


def tune_summary(result: TuneResult, robot: CableRobot, out: str) -> str:
    """The lines ``cdpr-drake tune`` prints."""
    s = result.setup
    c = s.config
    lines = [
        f"'{robot.name}': {c.controller} loop, control period {c.number('control_period') * 1e3:g} ms, cable step "
        f"{c.number('time_step') * 1e3:.3g} ms (largest stable {s.stable_step * 1e3:.3g} ms)"
    ]
    if s.rates:
        loop = {
            "control_rate_hz": 1 / c.number("control_period"),
            "rate_choice": s.rate_choice,
            "rates_tried": [t.as_dict() for t in s.rates],
        }
        lines.append("  control rate " + rate_note(loop, robot.n_cables, time_step=c.number("time_step")))
    describe = controller_variant(c.controller).describe
    lines += describe(c, s.design) if describe is not None else []
    for report in s.reports:
        lines.append("  " + report.describe())
    verdict = "met" if s.met else "NOT met at every pose (see the modes above)"
    lines.append("  targets (platform modes damped >= 0.2, others >= 0.05, gain margin >= 2): " + verdict)
    if result.faster is not None:
        f = result.faster
        lines.append(
            f"  at {1 / f.config.number('control_period'):g} Hz they are met (gain margin {f.worst.gain_margin:.2f}, "
            f"platform damping {min(r.platform_damping for r in f.reports):.3f}): control_period: auto, or "
            f"{f.config.number('control_period'):g}, in the settings chooses it"
        )
    lines.append(f"  wrote {out}")
    return "\n".join(lines)
