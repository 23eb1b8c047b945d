"""The tune job (``cdpr-drake tune``): the loop designed from the robot's model, printed and written as settings.

The settings file holds every field of the run's resolved
:class:`cdpr_drake.settings.simulation.SimulationConfig` that the design chose (the
controller, the cable step, the gains), so that ``simulate --config`` runs
exactly the loop that was checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import yaml
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common.files import write_text_atomic
from cdpr_drake.diagrams.loop import plan_poses
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.loop import LoopSetup, check_poses, setup_loop
from cdpr_drake.settings.simulation import AUTO, SimulationConfig


@dataclass(frozen=True)
class TuneResult:
    """The designed loop and the settings written."""

    setup: LoopSetup
    settings: dict


def tune_job(
    robot: CableRobot, trajectory: PiecewisePolynomial, space: str, config: SimulationConfig, out: str
) -> TuneResult:
    """Designs the loop of ``config.controller`` for ``robot`` at the plan's poses and writes ``out`` (YAML).

    Any gains, cable step or computed-torque frequency in ``config`` are
    designed anew ("auto"); the other settings are kept.
    """
    config = config.replace(kp=AUTO, ki=AUTO, kd=AUTO, time_step=AUTO, ct_frequency_hz=AUTO)
    setup = setup_loop(robot, config, check_poses(robot, plan_poses(robot, trajectory, space)))
    c = setup.config
    settings: dict = {"controller": c.controller, "control_period": c.control_period, "time_step": c.time_step}
    if c.controller == "pid":
        settings.update(kp=c.per_cable("kp"), ki=c.per_cable("ki"), kd=c.per_cable("kd"))
    else:
        settings.update(
            kp=c.per_cable("kp"),
            kd=c.per_cable("kd"),
            ct_frequency_hz=c.number("ct_frequency_hz"),
            ct_damping=c.ct_damping,
            ct_regularization=c.ct_regularization,
        )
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
    if c.controller == "pid":
        for name in ("kp", "ki", "kd"):
            values = np.asarray(getattr(c, name))
            lines.append(f"  {name}: {values.min():.4g} .. {values.max():.4g} (one per cable)")
        if s.design is not None:
            lines.append(f"  servo bandwidth {s.design.bandwidth / (2 * np.pi):.2f} Hz, damping {s.design.damping:g}")
    else:
        lines.append(f"  natural frequency {c.number('ct_frequency_hz'):.3g} Hz, damping ratio {c.ct_damping:g}")
    for report in s.reports:
        lines.append("  " + report.describe())
    verdict = "met" if s.met else "NOT met at every pose (see the modes above)"
    lines.append("  targets (platform modes damped >= 0.2, others >= 0.05, gain margin >= 2): " + verdict)
    lines.append(f"  wrote {out}")
    return "\n".join(lines)
