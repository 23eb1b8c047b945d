"""The ``cdpr-drake`` command: parses arguments and calls the package.

Errors a user can cause are printed as one line starting with ``error:``
(exit status 2); ``--verbose`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Callable, Sequence

import numpy as np

from cdpr_drake.errors import CdprError
from cdpr_drake.robot import CableRobot

_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {}


def _command(name: str):
    def register(fn: Callable[[argparse.Namespace], int]):
        _COMMANDS[name] = fn
        return fn

    return register


def _robot(args: argparse.Namespace) -> CableRobot:
    return CableRobot.load(args.robot)


# ----------------------------------------------------------------------- info
def robot_summary(robot: CableRobot) -> str:
    """A one-screen text summary: anchors, limits and the Jacobian at home."""
    from cdpr_drake.kinematics import inverse_kinematics, jacobian

    home = robot.home_pose
    lengths = inverse_kinematics(robot, home)
    J = jacobian(robot, home)
    sv = np.linalg.svd(J, compute_uv=False)
    redundancy = (
        f"redundancy {robot.redundancy}" if robot.redundancy else "not redundant (n = 6: tensions cannot be adjusted)"
    )
    lines = [
        f"robot '{robot.name}': {robot.n_cables} cables, {redundancy}",
        f"platform mass {robot.mass:g} kg; home pose xyz {np.round(home[:3], 4).tolist()} m, "
        f"rpy {np.round(np.rad2deg(home[3:]), 3).tolist()} deg",
        "",
        f"{'cable':<12}{'U_i in W (m)':>30}{'S_i in P (m)':>30}{'l_i home':>10}"
        f"{'f_min':>8}{'f_max':>8}{'pulley r':>10}",
    ]
    for i in range(robot.n_cables):
        U = " ".join(f"{v:9.4f}" for v in robot.frame_anchors[i])
        S = " ".join(f"{v:9.4f}" for v in robot.platform_anchors[i])
        lines.append(
            f"{robot.cable_names[i]:<12}{U:>30}{S:>30}{lengths[i]:10.4f}"
            f"{robot.f_min[i]:8.2f}{robot.f_max[i]:8.2f}{robot.pulley_radii[i]:10.4f}"
        )
    lines += [
        "",
        f"cable length limits {robot.length_min.min():g} .. {robot.length_max.max():g} m",
        "Jacobian J at home (l_dot = J [v; w]):",
        "  singular values " + " ".join(f"{s:.4g}" for s in sv),
        f"  condition number {sv[0] / sv[-1]:.4g}",
    ]
    return "\n".join(lines)


@_command("info")
def _info(args: argparse.Namespace) -> int:
    print(robot_summary(_robot(args)))
    return 0


@_command("demo")
def _demo(args: argparse.Namespace) -> int:
    print(robot_summary(_robot(args)))
    return 0


# ----------------------------------------------------------------------- main
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cdpr-drake",
        description="Cable-driven parallel robots in Drake.",
        epilog="Example: cdpr-drake info --robot seed",
    )
    parser.add_argument("--verbose", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, help_text: str, example: str) -> argparse.ArgumentParser:
        p = sub.add_parser(
            name,
            help=help_text,
            description=help_text,
            epilog=textwrap.dedent(f"Example:\n  {example}"),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.add_argument(
            "--robot",
            default="seed",
            help="a preset (seed, seed_crossed, ipanema2) or a robot YAML file (default: seed)",
        )
        p.add_argument("--verbose", action="store_true", help="show tracebacks of errors")
        return p

    add(
        "info",
        "Print a robot's anchors, limits and Jacobian conditioning at home.",
        "cdpr-drake info --robot seed_crossed",
    )
    demo = add("demo", "Run the main job on the built-in defaults.", "cdpr-drake demo --out results/demo")
    demo.add_argument("--out", default="results/demo", help="output folder")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cdpr-drake`` console script."""
    args = _parser().parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except CdprError as e:
        if args.verbose:
            raise
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
