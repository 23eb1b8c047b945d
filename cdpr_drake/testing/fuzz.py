"""Hostile inputs for the file loaders: the project's fuzz tests and ``benchmarks/fuzz_loaders.py``.

:func:`variants` turns one valid file (bytes) into malformed ones: random
byte flips, insertions (non-UTF-8 bytes and NULs among them), deletions and
truncations; a scalar replaced by a hostile value (a 400-digit integer, 1e400,
NaN, a boolean where a number goes, a string where a boolean goes, a huge or
negative magnitude, an empty list, a mapping); and, for YAML, whole hostile
documents (alias bombs, nesting 500 deep, duplicate keys, Python tags).
:func:`run_loader` feeds one variant to a loader and classifies the outcome.
"""

from __future__ import annotations

import os
import re
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import yaml as pyyaml

from cdpr_drake.calibration import read_calibration_csv
from cdpr_drake.common.errors import CdprError
from cdpr_drake.construction import load_plan
from cdpr_drake.diagrams.simulation import simulate
from cdpr_drake.kinematics.loop_closure import forward_kinematics, inverse_kinematics
from cdpr_drake.model.presets import SHIPPED_CASPR_DIR
from cdpr_drake.model.robot import POSITIVE_MIN, RANGES, CableRobot
from cdpr_drake.planning.trajectories import default_trajectory, sample_times
from cdpr_drake.planning.waypoints import build_trajectory, load_waypoints
from cdpr_drake.settings.simulation import load_config

HOSTILE_SCALARS = (
    "1" + "0" * 400,
    "-" + "9" * 330,
    "1e400",
    "-1e308",
    "1e300",
    ".nan",
    ".inf",
    "-.inf",
    "true",
    "false",
    '"false"',
    '"0.1"',
    "null",
    "[]",
    "{}",
    "[1, 2]",
    "0",
    "-1",
    "1e-300",
    "0x7fffffffffffffff",
    "~",
    "!!binary AAAA",
    "'" + "x" * 5000 + "'",
    "*undefined",
    # Digits that are not ASCII (Python's float() takes the first four), and an underscore.
    "１２",
    "٣",
    "²",
    "1_0",
    '"０.００１"',
    # Every YAML core tag with content it cannot build, and dates that do not exist.
    "!!int abc",
    "!!int ''",
    "!!float .",
    "!!bool maybe",
    "!!null x",
    "!!timestamp x",
    "!!seq x",
    "!!map x",
    "!!set x",
    "!!omap x",
    "!!pairs x",
    "!!merge x",
    "2024-02-30",
    "2024-13-01",
    "2024-01-01 25:61:00",
    "1" + "0" * 5000,  # beyond Python's 4,300-digit limit on int()
)

_YAML_BOMB = (
    b'a: &a ["x","x","x","x","x","x","x","x","x"]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n'
    b"c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\nd: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n"
    b"e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\nf: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\n"
    b"g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\nh: [*g,*g,*g,*g,*g,*g,*g,*g,*g]\n"
)

_YAML_DOCUMENTS = (
    _YAML_BOMB,
    b"a: " + b"[" * 500 + b"]" * 500 + b"\n",
    b"a: " + b"{b: " * 500 + b"1" + b"}" * 500 + b"\n",
    b"!!python/object/apply:os.system ['echo pwned']\n",
    b"a: !!python/name:os.system\n",
    b"",
    b"\xef\xbb\xbf",
    b"\xff\xfe\x00a\x00:\x00",
    b"--- 1\n--- 2\n",
    b"- 1\n- 2\n",
    b"just a string\n",
    b"a: 1\na: 2\n",
    b"\x00\x00\x00",
)


@dataclass(frozen=True)
class Outcome:
    """One variant's fate: ``kind`` is "ok", "error" (a clean CdprError), "bad_message", "crash" or "hang"."""

    kind: str
    detail: str
    seconds: float


def variants(seed: bytes, rng: np.random.Generator, count: int, yaml: bool = False) -> Iterator[tuple[str, bytes]]:
    """``count`` (description, bytes) variants of the valid file ``seed``."""
    documents = _YAML_DOCUMENTS if yaml else ()
    for k in range(count):
        r = rng.random()
        if k < len(documents):
            yield f"document {k}", documents[k]
        elif r < 0.45:
            yield _replace_scalar(seed, rng)
        elif r < 0.6:
            yield _duplicate_line(seed, rng) if yaml else _flip(seed, rng)
        elif r < 0.75:
            yield _flip(seed, rng)
        elif r < 0.85:
            yield _insert(seed, rng)
        elif r < 0.93:
            cut = int(rng.integers(0, max(len(seed), 1)))
            yield f"truncated at byte {cut}", seed[:cut]
        else:
            a = int(rng.integers(0, max(len(seed), 1)))
            b = min(len(seed), a + int(rng.integers(1, 200)))
            yield f"bytes {a}..{b} deleted", seed[:a] + seed[b:]


_SCALAR = re.compile(rb"(?<![\w.])(-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?|true|false)(?![\w.])")


def _replace_scalar(seed: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    matches = list(_SCALAR.finditer(seed))
    if not matches:
        return _flip(seed, rng)
    m = matches[int(rng.integers(len(matches)))]
    value = HOSTILE_SCALARS[int(rng.integers(len(HOSTILE_SCALARS)))].encode()
    return f"scalar at byte {m.start()} -> {value[:20]!r}", seed[: m.start()] + value + seed[m.end() :]


def _duplicate_line(seed: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    lines = seed.split(b"\n")
    keyed = [i for i, line in enumerate(lines) if re.match(rb"^\s*[A-Za-z_]+:", line)]
    if not keyed:
        return _flip(seed, rng)
    i = keyed[int(rng.integers(len(keyed)))]
    return f"line {i + 1} repeated", b"\n".join(lines[: i + 1] + [lines[i]] + lines[i + 1 :])


def _flip(seed: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    data = bytearray(seed)
    for _ in range(int(rng.integers(1, 6))):
        if data:
            data[int(rng.integers(len(data)))] = int(rng.integers(256))
    return "bytes flipped", bytes(data)


def _insert(seed: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    at = int(rng.integers(0, len(seed) + 1))
    junk = bytes(rng.choice([0x00, 0xFF, 0xFE, 0xC3, 0x80, 0x0A, 0x7B, 0x5B, 0x22, 0x26], int(rng.integers(1, 8))))
    return f"bytes {junk!r} inserted at {at}", seed[:at] + junk + seed[at:]


READINGS_DOC = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "docs",
                            "reliability.md")  # fmt: skip
"""The checkout's docs/reliability.md, whose table says how each YAML form reads."""


def yaml_readings(path: str = READINGS_DOC) -> list[tuple[str, str]]:
    """The (YAML text, reading) rows of docs/reliability.md's table, between its ``yaml-readings`` markers
    (read by tests/test_yaml_values.py and benchmarks/fuzz_cli.py)."""
    with open(path, encoding="utf-8") as f:
        block = f.read().split("<!-- yaml-readings")[1].split("<!-- end yaml-readings -->")[0]
    rows = []
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`"):
            rows.append((cells[0].strip("`"), cells[1].strip("`")))
    return rows


def run_loader(load: Callable[[str], object], path: str, data: bytes, timeout: float = 20.0) -> Outcome:
    """Writes ``data`` to ``path``, calls ``load(path)`` and classifies what happened.

    A clean error is a :class:`CdprError` whose message is one line of at most
    400 characters; anything else raised is a crash; a call longer than
    ``timeout`` seconds is a hang (interrupted by SIGALRM in the main thread).
    """
    with open(path, "wb") as f:
        f.write(data)
    use_alarm = hasattr(signal, "SIGALRM") and threading.current_thread() is threading.main_thread()

    def on_alarm(signum, frame):  # noqa: ARG001
        raise TimeoutError

    previous = signal.signal(signal.SIGALRM, on_alarm) if use_alarm else None
    if use_alarm:
        signal.setitimer(signal.ITIMER_REAL, timeout)
    t0 = time.perf_counter()
    try:
        load(path)
        kind, detail = "ok", ""
    except CdprError as e:
        text = str(e)
        kind = "error" if "\n" not in text and 0 < len(text) <= 400 else "bad_message"
        detail = text
    except TimeoutError:
        kind, detail = "hang", f"over {timeout:g} s"
    except Exception as e:  # noqa: BLE001 - the point: anything else is a finding
        kind, detail = "crash", f"{type(e).__name__}: {e}"
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
    seconds = time.perf_counter() - t0
    if os.path.exists(path):
        os.unlink(path)
    return Outcome(kind, detail[:500], seconds)


def special_files(workdir: str) -> dict[str, str]:
    """Paths that are not regular files, by kind: a FIFO (reading it would block forever with no writer),
    a character device that never ends, one that is empty, and a folder."""
    fifo = os.path.join(workdir, "fifo")
    if not os.path.exists(fifo) and hasattr(os, "mkfifo"):
        os.mkfifo(fifo)
    found = {"a FIFO": fifo, "/dev/zero": "/dev/zero", "/dev/null": "/dev/null", "a folder": workdir}
    return {kind: path for kind, path in found.items() if os.path.exists(path)}


EXTREME_FIELDS = (
    "mass", "f_min", "f_max", "cable_EA", "cable_damping", "spool_radius", "rotor_inertia",
    "spool_viscous_friction", "spool_coulomb_friction", "torque_max", "cable_weight", "pulley_radii",
)  # fmt: skip
"""The physical fields of a robot file the extreme variants set to the edges of their ranges."""


def extreme_robot_files(robot: CableRobot) -> Iterator[tuple[str, bytes]]:
    """``robot``'s file with one physical field (every cable) at an edge of its range: the range's ends,
    its least positive value, just beyond, and far inside (what a simulation must run or refuse cleanly)."""
    base = pyyaml.safe_load(robot.to_yaml())
    for name in EXTREME_FIELDS:
        lo, hi, _ = RANGES[name]
        least = POSITIVE_MIN.get(name, lo)
        for value in dict.fromkeys([lo, least, least * 10, hi, hi * 0.999, hi * 10, 1e-300]):
            data = dict(base)
            data[name] = float(value)
            if name == "f_min":
                data["f_max"] = max(float(value) * 2, 1.0) if value < 1e7 else 1e8
            yield f"{name}: {value:g}", pyyaml.safe_dump(data, sort_keys=False).encode()


def simulate_briefly(path: str, seconds: float = 0.05) -> object:
    """Loads the robot file at ``path`` and simulates its default move for ``seconds`` on the defaults."""
    robot = CableRobot.from_yaml(path)
    log = simulate(robot, default_trajectory(robot), t_final=seconds)
    if not np.all(np.isfinite(log.metrics["rms_position_error_m"])):
        raise RuntimeError("the simulation ran but its tracking error is not finite")
    return log


@dataclass(frozen=True)
class FileKind:
    """A loader under test: a valid seed file, the call that reads a file, and whether it is YAML."""

    seed: bytes
    load: Callable[[str], object]
    yaml: bool


def file_kinds(workdir: str) -> dict[str, FileKind]:
    """Every file the toolkit reads, with a valid seed: robot, waypoint, plan, settings YAML, DXF, CASPR, CSV.

    A robot that loads is also put through IK and a cold FK (the compiled kernels), and waypoints that
    load are also built into Drake's spline and sampled, so that what the loader lets through cannot
    crash what comes next. ``workdir`` receives the helper files some loaders need (a plan naming the DXF).
    """

    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the checkout
    seed = CableRobot.preset("seed")
    bodies = os.path.join(SHIPPED_CASPR_DIR, "IPAnema_2", "IPAnema_2_bodies.xml")
    cables = os.path.join(SHIPPED_CASPR_DIR, "IPAnema_2", "IPAnema_2_cables.xml")

    def read(path: str) -> bytes:
        with open(path, "rb") as f:
            return f.read()

    def kinematics(robot: CableRobot) -> object:
        # Past the loader: an accepted robot must also go through the compiled kernels (IK, cold FK).

        return forward_kinematics(robot, inverse_kinematics(robot, robot.home_pose), max_starts=10)

    def waypoints_and_trajectory(path: str) -> object:
        # Past the loader: accepted waypoints must also build Drake's spline and its sample times.

        traj, _ = build_trajectory(seed, load_waypoints(path))
        return sample_times(traj, 100.0)

    def plan_with_dxf(path: str) -> object:
        plan = os.path.join(workdir, "dxf_plan.yaml")
        with open(plan, "w", encoding="utf-8") as f:
            f.write(
                "brick: {length: 0.040, width: 0.019, height: 0.012}\nmortar_joint: 0.002\n"
                f"dxf: {{file: '{path}', wall_layer: WALLS, door_layer: DOORS, units: mm}}\n"
            )
        return load_plan(plan)

    rng = np.random.default_rng(0)
    rows = ["l0,l1,l2,l3,l4,l5,l6,l7,d0,d1,d2"] + [
        ",".join(f"{v:.6f}" for v in np.r_[0.3 + 0.01 * rng.random(8), 0.1 + 0.01 * rng.random(3)]) for _ in range(8)
    ]
    config = b"control_period: 1.0e-3\nintegrator: semi_explicit_euler\npid: {kp: 0.5}\nfeedforward: true\n"
    config += b"encoders:\n  counts: 4096\n"
    kinds = {
        "robot YAML": FileKind(seed.to_yaml().encode(), lambda p: kinematics(CableRobot.from_yaml(p)), True),
        "waypoint YAML": FileKind(
            read(os.path.join(here, "examples", "waypoints_tour.yaml")), waypoints_and_trajectory, True
        ),
        "plan YAML": FileKind(read(os.path.join(here, "examples", "plan_house.yaml")), load_plan, True),
        "settings YAML": FileKind(config, load_config, True),
        "CASPR bodies XML": FileKind(read(bodies), lambda p: kinematics(CableRobot.from_caspr(p, cables)), False),
        "CASPR cables XML": FileKind(read(cables), lambda p: kinematics(CableRobot.from_caspr(bodies, p)), False),
        "calibration CSV": FileKind(
            ("\n".join(rows) + "\n").encode(), lambda p: read_calibration_csv(p, seed, 3), False
        ),
    }
    try:
        kinds["DXF drawing"] = FileKind(_dxf_seed(os.path.join(workdir, "seed.dxf")), plan_with_dxf, False)
    except ImportError:
        pass  # ezdxf is the optional dxf extra
    return kinds


def _dxf_seed(path: str) -> bytes:
    """A small valid drawing: a closed 200 x 140 mm wall outline and a door on it (mm)."""
    import ezdxf

    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    msp.add_lwpolyline([(-100, -70), (100, -70), (100, 70), (-100, 70)], close=True, dxfattribs={"layer": "WALLS"})
    msp.add_line((-20, -70), (20, -70), dxfattribs={"layer": "DOORS"})
    doc.saveas(path)
    with open(path, "rb") as f:
        return f.read()
