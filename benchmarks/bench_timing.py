"""Time-optimal single moves (issue 30): random point-to-point moves, optimal against hand-timed.

Run: .venv/bin/python benchmarks/bench_timing.py [--moves 100] [--simulate 100] [--seed 0]

For each of the seed, seed_crossed and building robots: ``--moves`` random straight moves at the home
orientation between poses the cables hold at rest (the building robot carrying an NF brick, 3.6 kg,
lumped at the platform's centre of mass as the station carries a payload), each timed twice: by hand
(the build's quintic at its settings' speed and acceleration,
:func:`cdpr_drake.construction.sequence.hand_duration`) and optimally
(:func:`cdpr_drake.planning.timing.time_optimal` within the build settings' winch limits and tension
margin, smoothed as the build smooths it). Every move is then checked three ways, none of them the
timing's own zonotope facets:

* an independent LP per sample (scipy's HiGHS, every 5 ms of the timed trajectory, from the trajectory's
  own derivatives): tensions within [f_min + margin', f_max - margin'] balancing gravity, the payload and
  the inertial wrench, margin' the timing's margin less 1 % of it;
* :func:`cdpr_drake.planning.checks.check_trajectory` at 500 Hz (minimum-norm tensions, winch speed,
  acceleration and torque against the limits);
* the first ``--simulate`` moves simulated in the Drake station with the build's settings (the
  feed-forward's tension margin the timing's): no slack, tensions within [f_min, f_max]; the hand-timed
  move simulated beside it ("hand sim bad"). Where the shipped gains do not hold the loop at a pose of
  the move (the station refuses them), the move runs on gains designed for it (``pid.kp: auto``, as
  ``cdpr-drake tune`` designs them: "retuned"), and is not simulated if those do not hold it either
  ("unstable").

Prints one row per robot and the worst cases.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.optimize import linprog

from cdpr_drake import CableRobot
from cdpr_drake.common.errors import ConfigError, TrajectoryError
from cdpr_drake.construction.sequence import FULL_SIZE_SETTINGS, BuildSettings, hand_duration
from cdpr_drake.diagrams.loop import LoopOptions, build_diagram
from cdpr_drake.diagrams.simulation import run
from cdpr_drake.kinematics.loop_closure import structure_matrix
from cdpr_drake.planning.checks import check_trajectory, sample_motion
from cdpr_drake.planning.timing import TimingLimits, time_optimal
from cdpr_drake.planning.trajectories import stop_and_go_path
from cdpr_drake.settings.simulation import default_settings
from cdpr_drake.statics.payload import PayloadSchedule, motion_wrench
from cdpr_drake.statics.workspace import capacity_margin, sample_poses
from cdpr_drake.views import plots

ROBOTS = {
    "seed": (BuildSettings(), 0.0),
    "seed_crossed": (BuildSettings(), 0.0),
    "building": (FULL_SIZE_SETTINGS, 3.6),
}
"""Robot: (its build settings, the payload it carries, kg)."""


def random_moves(robot: CableRobot, count: int, rng: np.random.Generator, mass: float, limits: TimingLimits):
    """``count`` pairs of level poses whose straight line the cables hold at rest with the timing's tension
    margin (a positive capacity margin at 11 points along it, with the payload, the winches' torque, and a
    static margin of at least twice the asked one, so that the timing keeps it); and how many drawn lines
    were refused for that (lines near the workspace's edge, where even the hand timing goes slack in the
    station)."""
    pool = sample_poses(robot, 8 * count, rng, max_angle=0.0)
    pool[:, 3:] = 0.0
    moves, refused = [], 0
    while len(moves) < count:
        a, b = pool[rng.integers(len(pool), size=2)]
        if np.linalg.norm(a[:3] - b[:3]) < 1e-3:
            continue
        line = a + np.linspace(0, 1, 11)[:, None] * (b - a)
        if capacity_margin(robot, line, payload_mass=mass)[0].min() <= 0:
            refused += 1
            continue
        try:
            trial = time_optimal(robot, (a, b), limits, payload_mass=mass, p_PoPayload_P=robot.p_PoPcm_P, grid=8)
        except TrajectoryError:
            refused += 1
            continue
        if trial.tension_margin < limits.tension_margin:  # the line's static margin is below twice the asked one
            refused += 1
            continue
        moves.append((a, b))
    return moves, refused


def lp_infeasible(robot, traj, timing, mass, offset, rate_hz=200.0) -> int:
    """Samples where no tensions within the timing's limits (less 1 % of its margin) balance the wrench."""
    t, poses, twists, acc, *_ = sample_motion(robot, traj, "task", rate_hz)
    payload = PayloadSchedule([-1.0], [1e9], [mass], [offset]) if mass > 0 else 0.0
    wrench = motion_wrench(robot, t, poses, twists, acc, payload)
    A = structure_matrix(robot, poses)
    m = 0.99 * timing.tension_margin
    bounds = list(zip(robot.f_min + m, robot.f_max - m, strict=True))
    bad = 0
    for k in range(t.size):
        res = linprog(np.zeros(robot.n_cables), A_eq=A[k], b_eq=-wrench[k], bounds=bounds, method="highs")
        bad += res.status != 0
    return bad


def study(name: str, count: int, simulate: int, rng: np.random.Generator) -> dict:
    robot = CableRobot.preset(name)
    settings, mass = ROBOTS[name]
    offset = robot.p_PoPcm_P  # the brick lumped at the platform's centre of mass, as the station carries one
    limits = TimingLimits(settings.winch_speed, settings.winch_acceleration, settings.tension_margin)
    config = default_settings(robot, build=True).replace(
        tension_margin=settings.tension_margin
    )  # the feed-forward's = the timing's
    moves, refused = random_moves(robot, count, rng, mass, limits)
    ratios, lp_bad, check_bad, hand_bad, sim_bad, seconds, sim_lo, sim_hi = [], 0, 0, 0, 0, [], np.inf, 0.0
    simulated = unstable = retuned = hand_sim_bad = 0
    worst = ""
    for j, (a, b) in enumerate(moves):
        d = float(np.linalg.norm(b[:3] - a[:3]))
        hand = hand_duration(d, settings.speed, settings.acceleration, settings.min_move_time)
        t0 = time.perf_counter()
        timing = time_optimal(
            robot, (a, b), limits, payload_mass=mass, p_PoPayload_P=offset, smoothing=settings.timing_smoothing
        )
        seconds.append(time.perf_counter() - t0)
        ratios.append(timing.duration / hand)
        if timing.duration > hand:
            worst += f"\n  {name} move {j}: optimal {timing.duration:.3f} s > hand {hand:.3f} s ({d:.3f} m)"
        traj = timing.trajectory()
        bad = lp_infeasible(robot, traj, timing, mass, offset)
        lp_bad += bad
        kw = dict(v_max=settings.winch_speed, a_max=settings.winch_acceleration, payload_mass=mass)
        report = check_trajectory(robot, traj, "task", rate_hz=500.0, loop_bandwidth_hz=None, **kw)
        if not report.ok:
            check_bad += 1
            worst += f"\n  {name} move {j}: check: {report.violations[0]}"
        hand_traj = stop_and_go_path(np.array([a, b]), np.array([0.0, hand]))
        hand_ok = check_trajectory(robot, hand_traj, "task", rate_hz=500.0, loop_bandwidth_hz=None, **kw).ok
        hand_bad += not hand_ok
        if j < simulate:
            move_config = config
            try:
                station = build_diagram(robot, traj, config, LoopOptions(payload_mass=mass), space="task")
            except ConfigError:  # the shipped gains do not hold the loop at some pose: gains designed for the move
                move_config = config.replace(pid={"kp": "auto", "ki": "auto", "kd": "auto"})
                try:
                    station = build_diagram(robot, traj, move_config, LoopOptions(payload_mass=mass), space="task")
                    retuned += 1
                except ConfigError as e:
                    unstable += 1
                    worst += f"\n  {name} move {j}: not simulated: {e}"
                    continue
            simulated += 1
            hand_log = run(build_diagram(robot, hand_traj, move_config, LoopOptions(payload_mass=mass), space="task"))
            h = hand_log.metrics
            hand_sim_bad += (
                bool(h["slack_events"])
                or h["min_tension_n"] < robot.f_min.min()
                or h["max_tension_n"] > robot.f_max.max()
            )
            log = run(station, t_final=traj.end_time() + 0.5)
            m = log.metrics
            sim_lo, sim_hi = min(sim_lo, m["min_tension_n"]), max(sim_hi, m["max_tension_n"])
            if m["slack_events"] or m["min_tension_n"] < robot.f_min.min() or m["max_tension_n"] > robot.f_max.max():
                sim_bad += 1
                worst += f"\n  {name} move {j}: simulated tensions {m['min_tension_n']:.2f}..{m['max_tension_n']:.2f} N"
    return dict(
        robot=name,
        moves=len(moves),
        refused=refused,
        median_ratio=statistics.median(ratios),
        max_ratio=max(ratios),
        slower=sum(r > 1 for r in ratios),
        lp_bad=lp_bad,
        check_bad=check_bad,
        hand_bad=hand_bad,
        simulated=simulated,
        unstable=unstable,
        retuned=retuned,
        sim_bad=sim_bad,
        hand_sim_bad=hand_sim_bad,
        sim_range=(sim_lo, sim_hi),
        ms=1e3 * statistics.median(seconds),
        worst=worst,
    )


def plot(path: str) -> None:
    """The building robot's move from the feeder across the house with a brick, optimal and by hand."""
    robot = CableRobot.preset("building")
    s = FULL_SIZE_SETTINGS
    a, b = np.array([0.5, 1.5, 2.0, 0, 0, 0]), np.array([4.5, -3.5, 1.2, 0, 0, 0])
    limits = TimingLimits(s.winch_speed, s.winch_acceleration, s.tension_margin)
    timing = time_optimal(robot, (a, b), limits, payload_mass=3.6, p_PoPayload_P=robot.p_PoPcm_P)
    hand = hand_duration(float(np.linalg.norm(b[:3] - a[:3])), s.speed, s.acceleration, s.min_move_time)
    plots.timing_figure(timing, path, "building robot, feeder to a far corner with a brick (6.5 m)", hand)
    print(f"wrote {path}: optimal {timing.duration:.2f} s, by hand {hand:.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--moves", type=int, default=100, help="random moves per robot")
    parser.add_argument("--simulate", type=int, default=100, help="of them, simulated in the station")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robots", nargs="*", default=list(ROBOTS))
    parser.add_argument("--plot", help="also draw a building move's timing into this PNG (docs/images/)")
    args = parser.parse_args()
    if args.plot:
        plot(args.plot)
    rng = np.random.default_rng(args.seed)
    rows = [study(name, args.moves, args.simulate, rng) for name in args.robots]
    print(f"{'robot':<14}{'moves':>6}{'refused':>8}{'T opt/hand':>12}{'worst':>7}{'slower':>7}{'LP bad':>8}"
          f"{'check bad':>10}{'hand bad':>9}{'simulated':>10}{'retuned':>8}{'unstable':>9}{'sim bad':>8}"
          f"{'hand sim bad':>13}{'sim T N':>16}"
          f"{'ms/move':>8}")  # fmt: skip
    for r in rows:
        print(
            f"{r['robot']:<14}{r['moves']:>6}{r['refused']:>8}{r['median_ratio']:>12.3f}{r['max_ratio']:>7.3f}{r['slower']:>7}"
            f"{r['lp_bad']:>8}{r['check_bad']:>10}{r['hand_bad']:>9}{r['simulated']:>10}{r['retuned']:>8}{r['unstable']:>9}"
            f"{r['sim_bad']:>8}{r['hand_sim_bad']:>13}"
            f"{r['sim_range'][0]:>8.1f}..{r['sim_range'][1]:<7.1f}{r['ms']:>8.1f}"
        )
    for r in rows:
        if r["worst"]:
            print(r["worst"])


if __name__ == "__main__":
    main()
