"""Every command's arguments, special output paths and YAML number forms, fuzzed: one clean refusal each?

Run: .venv/bin/python benchmarks/fuzz_cli.py [seed]   (about 2,500 variants, a few minutes)

Three families, run in this process through ``cdpr_drake.cli.main`` (the command line without its start-up)
and the library's loaders:

- **arguments**: every numeric, count, host and fault option of every command given malformed values
  (non-ASCII digits, nan, inf, 1e400, hex, base 60, empty, huge, negative, spaces);
- **paths**: every file option (``--out``, ``--robot``, ``--waypoints``, ``--config``, ``--scenario``,
  ``--plan``, ``--data``, a sweep's spec) given a FIFO, a symbolic link, a dangling link, a socket, a folder,
  a read-only folder, ``/dev/null``, ``/dev/full``, ``/proc/x``, ``/sys/x``, a 300-byte name, a file that is
  not there; after each variant the special files are checked to be what they were;
- **readings**: every form of the table in docs/reliability.md ("How YAML values are read") in every
  numeric settings field, a robot's mass, a waypoint's time and a scenario's t_final, each checked against
  the table's reading (a number is read as that number, or refused only by its range; a string is refused).

A variant is **refused** (exit 2 with one ``error:`` line), **refused by the model** (valid input that
the plan's or the loop's check refused after its work), **ran** (exit 0 or 1: the input was valid), an
**internal error** (exit 3 or any exception), a **hang** (past 60 s with nothing printed) or a **slow
refusal** (refused after more than 1 s: the work started before the input was checked). The table gives
the counts per family and the slowest clean refusal (s); the lines after it, every variant that is not a
clean outcome.
"""

from __future__ import annotations

import ast
import collections
import contextlib
import io
import math
import os
import re
import signal
import socket
import stat
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HANG_S, SLOW_S = 60.0, 1.0

BAD_NUMBERS = ["nan", "inf", "-inf", "1e400", "-1e400", "１２", "٣", "1_0", "0x10", "1:30", "", " ", "abc", "1,5",
               "--", "-1", "0", "1e-320", "9" * 400, "+", ".", "1e", "²", "0b1", "1j", "NaN", "+inf", "Infinity",
               "1e308", "-0", "1e9", "1e15", "\t5", "5 ", "٥", "𝟓", "e5", "0x1p3", "1__0", "1.2.3", "\u22121",
               "1/2", "5%", "1e-9", "\x00", "5\n6", "0o7", "1e+", "0.0.0"]  # fmt: skip
BAD_COUNTS = [*BAD_NUMBERS, "2.5", "1e3", "-5", "10000000000000000000", "0", "1.0", "2e0", "0x2", "+-1", "1 2",
              "١", "3.", "-0", "99999999999999999", "1e1"]  # fmt: skip
BAD_HOSTS = ["evil host", "8.8.8.8", "localhost:80", "256.1.1.1", "no-such-host.invalid", "", "[::1]", "a" * 300,
             "1.2.3", "::ffff:8.8.8.8", "localhost\n"]  # fmt: skip
BAD_FAULTS = ["cable_break", "cable_break:0", "cable_break:0:nan", "cable_break:99:1.0", "nothing:0:1.0",
              "cable_break:0:1e400", "winch_saturation:0:1.0:inf", "cable_break:0:-1", "cable_break:0:１",
              "cable_break::1.0", "::::", "encoder_slip:0:1.0:1e9"]  # fmt: skip


MODEL_REFUSAL = re.compile(r"is not feasible for robot|is unstable|breaks the robot's limits|gain margin")
"""Refusals that need the work: a plan checked against the robot, a loop designed (not malformed input)."""


class _Hang(BaseException):
    """Raised by the alarm in a variant past :data:`HANG_S` (not an Exception: the CLI does not catch it)."""


def _alarm(signum, frame):  # noqa: ARG001
    raise _Hang


def _run_cli(argv: list[str]) -> tuple[str, float, str]:
    """(outcome, seconds, detail) of ``cdpr-drake ARGV`` in this process."""
    from cdpr_drake import cli

    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    signal.setitimer(signal.ITIMER_REAL, HANG_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = cli.main(argv)
            except SystemExit as e:  # argparse's own refusal (a missing or unknown argument): exit 2
                status = e.code if isinstance(e.code, int) else 2
    except _Hang:  # past 60 s: a hang only if it said nothing (a valid teleop or sweep runs on, talking)
        quiet = not (out.getvalue().strip() or err.getvalue().strip())
        return ("hang" if quiet else "ran"), time.perf_counter() - t0, " ".join(argv)[:160]
    except BaseException as e:  # noqa: BLE001 - anything that escapes the CLI is an internal error
        return "internal", time.perf_counter() - t0, f"{type(e).__name__}: {e}"[:160]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    seconds = time.perf_counter() - t0
    text = err.getvalue().strip()
    if status == 2:
        lines = [line for line in text.splitlines() if line.startswith("error:") or ": error:" in line]
        if not lines:
            return "internal", seconds, f"exit 2 without an error line: {text[-160:]}"
        if seconds > SLOW_S and MODEL_REFUSAL.search(lines[-1]):
            return "refused by the model", seconds, lines[-1][:160]  # valid input the plan or loop check refused
        return ("slow refusal" if seconds > SLOW_S else "refused"), seconds, lines[-1][:160]
    if status in (0, 1):
        return "ran", seconds, ""
    return "internal", seconds, f"exit {status}: {text[-160:]}"


# ---------------------------------------------------------------- arguments
SWEEP = """name: fuzz
job: simulate
robot: seed
runs: 2
vary:
  plant.ea_error: {uniform: [-0.1, 0.1]}
metrics: [rms_position_error_m]
"""


def _sweep_spec(folder: str) -> str:
    path = os.path.join(folder, "sweep.yaml")
    with open(path, "w", encoding="utf-8") as f:
        f.write(SWEEP)
    return path


def _argument_variants(folder: str) -> list[tuple[str, list[str]]]:
    waypoints = os.path.join(ROOT, "examples", "waypoints_paper.yaml")
    sweep = _sweep_spec(folder)
    out = os.path.join(folder, "out")
    numeric = {
        ("workspace", "--resolution"): ["workspace", "--out", out],
        ("workspace", "--force"): ["workspace", "--resolution", "4", "--out", out],
        ("workspace", "--torque"): ["workspace", "--resolution", "4", "--out", out],
        ("trajectory", "--rate"): ["trajectory", "--waypoints", waypoints, "--out", out],
        ("trajectory", "--v-max"): ["trajectory", "--waypoints", waypoints, "--out", out],
        ("trajectory", "--a-max"): ["trajectory", "--waypoints", waypoints, "--out", out],
        ("trajectory", "--tension-margin"): ["trajectory", "--waypoints", waypoints, "--time-optimal", "--out", out],
        ("calibrate", "--poses"): ["calibrate", "--simulate", "--out", out],
        ("calibrate", "--anchor-error"): ["calibrate", "--simulate", "--poses", "12", "--out", out],
        ("calibrate", "--noise"): ["calibrate", "--simulate", "--poses", "12", "--out", out],
        ("calibrate", "--reading-noise"): ["calibrate", "--simulate", "--poses", "12", "--out", out],
        ("calibrate", "--length-noise"): ["calibrate", "--simulate", "--poses", "12", "--out", out],
        ("calibrate", "--seed"): ["calibrate", "--simulate", "--poses", "12", "--out", out],
        ("teleop", "--duration"): ["teleop"],
        ("build", "--layers"): ["build", "--out", out],
        ("sweep", "--workers"): ["sweep", sweep, "--out", out],
        ("sweep", "--dashboard-port"): ["sweep", sweep, "--out", out],
    }
    counts = {"--resolution", "--poses", "--seed", "--layers", "--workers", "--dashboard-port"}
    variants = []
    for (command, option), base in numeric.items():
        for value in BAD_COUNTS if option in counts else BAD_NUMBERS:
            variants.append((f"{command} {option} {value!r}", [*base, f"{option}={value}"]))
    for value in [*BAD_NUMBERS, "1,2", "1,2,3,4", "nan,0,0", "0,0,１", "1e400,0,0"]:
        variants.append((f"workspace --orientation {value!r}", ["workspace", "--resolution", "4",
                                                                  f"--orientation={value}", "--out", out]))  # fmt: skip
    for command in ("simulate", "teleop", "sweep"):
        for host in BAD_HOSTS:
            base = {"simulate": ["simulate", "--out", out], "teleop": ["teleop", "--duration", "1"],
                    "sweep": ["sweep", sweep, "--out", out]}[command]  # fmt: skip
            variants.append((f"{command} --host {host!r}", [*base, f"--host={host}"]))
    for fault in BAD_FAULTS:
        variants.append((f"simulate --fault {fault!r}", ["simulate", f"--fault={fault}", "--out", out]))
    return variants


# -------------------------------------------------------------------- paths
def _special_paths(folder: str) -> dict[str, str]:
    paths = {}
    fifo = os.path.join(folder, "fifo.yaml")
    os.mkfifo(fifo)
    paths["a FIFO"] = fifo
    target = os.path.join(folder, "target.yaml")
    with open(target, "w", encoding="utf-8") as f:
        f.write("not ours\n")
    link = os.path.join(folder, "link.yaml")
    os.symlink(target, link)
    paths["a symbolic link"] = link
    dangling = os.path.join(folder, "dangling.yaml")
    os.symlink(os.path.join(folder, "nowhere.yaml"), dangling)
    paths["a dangling link"] = dangling
    sock_path = os.path.join(folder, "socket.yaml")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(sock_path)
    paths["a socket"] = sock_path
    paths["a folder"] = os.path.join(folder, "a_folder")
    os.mkdir(paths["a folder"])
    read_only = os.path.join(folder, "read_only")
    os.mkdir(read_only)
    os.chmod(read_only, 0o555)
    paths["a read-only folder's file"] = os.path.join(read_only, "x.yaml")
    paths["/dev/null"], paths["/dev/full"], paths["/proc/x"], paths["/sys/x"] = (
        "/dev/null",
        "/dev/full",
        "/proc/x",
        "/sys/x",
    )
    paths["a 300-byte name"] = os.path.join(folder, "é" * 150)
    paths["no such file"] = os.path.join(folder, "missing", "nothing.yaml")
    paths["_socket"] = sock  # type: ignore[assignment]
    return paths


def _fingerprint(paths: dict[str, str]) -> dict[str, tuple]:
    prints = {}
    for name, path in paths.items():
        if name.startswith("_"):
            continue
        try:
            st = os.lstat(path)
            prints[name] = (stat.S_IFMT(st.st_mode), st.st_ino, st.st_rdev)
        except OSError:
            prints[name] = None
    return prints


def _loader_variants(paths: dict[str, str]):
    """(description, call) of every library loader on every special path: a CdprError or a load."""
    from cdpr_drake import CableRobot
    from cdpr_drake.calibration.data import read_calibration_csv
    from cdpr_drake.construction import load_plan
    from cdpr_drake.experiments.spec import load_spec
    from cdpr_drake.planning.waypoints import load_waypoints
    from cdpr_drake.settings.scenario import load_scenario
    from cdpr_drake.settings.simulation import load_config

    seed = CableRobot.load("seed")
    loaders = {
        "CableRobot.load": CableRobot.load,
        "load_config": load_config,
        "load_scenario": load_scenario,
        "load_waypoints": load_waypoints,
        "load_plan": load_plan,
        "load_spec": load_spec,
        "read_calibration_csv": lambda p: read_calibration_csv(p, seed, 3),
    }
    return [
        (f"{loader} {name}", lambda load=load, path=path: load(path))
        for loader, load in loaders.items()
        for name, path in paths.items()
        if not name.startswith("_")
    ]


def _path_variants(folder: str, paths: dict[str, str]) -> list[tuple[str, list[str]]]:
    out = os.path.join(folder, "out")
    options = {
        "info --robot": lambda p: ["info", "--robot", p],
        "workspace --out": lambda p: ["workspace", "--resolution", "4", "--out", p],
        "trajectory --waypoints": lambda p: ["trajectory", "--waypoints", p, "--out", out],
        "trajectory --out": lambda p: [
            "trajectory", "--waypoints", os.path.join(ROOT, "examples", "waypoints_paper.yaml"), "--out", p],
        "simulate --config": lambda p: ["simulate", "--config", p, "--out", out],
        "simulate --scenario": lambda p: ["simulate", "--scenario", p, "--out", out],
        "simulate --waypoints": lambda p: ["simulate", "--waypoints", p, "--out", out],
        "tune --out": lambda p: ["tune", "--out", p],
        "export --out": lambda p: ["export", "--out", p],
        "calibrate --data": lambda p: ["calibrate", "--data", p, "--out", out],
        "calibrate --out": lambda p: ["calibrate", "--simulate", "--poses", "12", "--out", p],
        "build --plan": lambda p: ["build", "--plan", p, "--out", out],
        "sweep spec": lambda p: ["sweep", p, "--out", out],
        "sweep --out": lambda p: ["sweep", _sweep_spec(folder), "--out", p],
        "simulate --robot": lambda p: ["simulate", "--robot", p, "--out", out],
        "tune --config": lambda p: ["tune", "--config", p, "--out", os.path.join(folder, "t.yaml")],
        "tune --waypoints": lambda p: ["tune", "--waypoints", p, "--out", os.path.join(folder, "t.yaml")],
        "build --config": lambda p: ["build", "--config", p, "--out", out],
        "calibrate --robot": lambda p: ["calibrate", "--robot", p, "--simulate", "--poses", "12", "--out", out],
        "export --robot": lambda p: ["export", "--robot", p, "--out", os.path.join(folder, "r.sdf")],
    }  # fmt: skip
    return [
        (f"{option} {name}", make(path))
        for option, make in options.items()
        for name, path in paths.items()
        if not name.startswith("_")
    ]


# ----------------------------------------------------------------- readings
def _reading(text: str):
    return {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}.get(text) if text in ("inf", "-inf", "nan") else (
        ast.literal_eval(text))  # fmt: skip


def _reading_variants(folder: str):
    """(description, check) pairs; check() returns (outcome, detail): "agrees" or "differs"."""
    from cdpr_drake import CableRobot
    from cdpr_drake.common.errors import CdprError
    from cdpr_drake.construction import load_plan
    from cdpr_drake.planning.waypoints import load_waypoints
    from cdpr_drake.settings.scenario import load_scenario
    from cdpr_drake.settings.simulation import load_config, numeric_ranges
    from cdpr_drake.testing.fuzz import yaml_readings

    seed_yaml = CableRobot.load("seed").to_yaml()
    ranges = numeric_ranges()
    fields = sorted(ranges)
    variants = []

    def check(load, got_of, want, in_range):
        try:
            got = got_of(load())
        except CdprError as e:
            refused = True
            message = str(e)
        else:
            refused = False
        if want == "refused" or isinstance(_reading(want), str) or isinstance(_reading(want), bool):
            return ("agrees", "") if refused else ("differs", f"read as {got!r}, the table says {want}")
        value = _reading(want)
        if value is None:  # null: the field's default where it has one (t_final), else no number
            return ("agrees", "") if refused or got is None else ("differs", f"read as {got!r}, the table says null")
        if refused:
            if in_range(value):
                return "differs", f"refused ({message[:100]}) though the table reads {want} within the range"
            return "agrees", ""
        same = got == value or (isinstance(value, float) and math.isnan(value) and math.isnan(got))
        return ("agrees", "") if same else ("differs", f"read as {got!r}, the table says {want}")

    for form, want in yaml_readings():
        for field in fields:
            lo, hi, open_lo = ranges[field]
            path = os.path.join(folder, f"settings_{len(variants)}.yaml")

            def load(path=path, field=field, form=form):
                with open(path, "w", encoding="utf-8") as f:
                    f.write(f"{field}: {form}\n")
                return load_config(path)

            def in_range(v, lo=lo, hi=hi, open_lo=open_lo, field=field):
                if field == "time_step":  # also a whole fraction of the default 1 ms control period
                    hi = 1e-3 if not math.isfinite(v) or v <= 0 or abs(1e-3 / v - round(1e-3 / v)) < 1e-9 else -1.0
                return math.isfinite(v) and (lo < v if open_lo else lo <= v) and v <= hi

            variants.append((f"settings {field}: {form}", lambda load=load, field=field, want=want, r=in_range: check(
                load, lambda c, field=field: c.get(field), want, r)))  # fmt: skip
        robot_path = os.path.join(folder, f"robot_{len(variants)}.yaml")

        def load_robot(path=robot_path, form=form):
            with open(path, "w", encoding="utf-8") as f:
                f.write(re.sub(r"(?m)^mass: .*$", f"mass: {form}", seed_yaml))
            return CableRobot.load(path)

        variants.append((f"robot mass: {form}", lambda load=load_robot, want=want: check(
            load, lambda r: r.mass, want, lambda v: math.isfinite(v) and 1e-6 <= v <= 1e6)))  # fmt: skip
        wp_path = os.path.join(folder, f"waypoints_{len(variants)}.yaml")

        def load_wp(path=wp_path, form=form):
            with open(path, "w", encoding="utf-8") as f:
                f.write(f"waypoints:\n  - {{xyz: [0, 0, 0.15], time: 0}}\n  - xyz: [0, 0, 0.16]\n    time: {form}\n")
            return load_waypoints(path)

        variants.append((f"waypoint time: {form}", lambda load=load_wp, want=want: check(
            load, lambda p: p.waypoints[1].time, want, lambda v: math.isfinite(v) and 1e-3 <= v <= 1e6)))  # fmt: skip
        sc_path = os.path.join(folder, f"scenario_{len(variants)}.yaml")

        def load_sc(path=sc_path, form=form):
            with open(path, "w", encoding="utf-8") as f:
                f.write(f"t_final: {form}\n")
            return load_scenario(path)

        variants.append((f"scenario t_final: {form}", lambda load=load_sc, want=want: check(
            load, lambda s: s.t_final, want, lambda v: math.isfinite(v) and 0 < v <= 1e6)))  # fmt: skip
        plan_path = os.path.join(folder, f"plan_{len(variants)}.yaml")

        def load_pl(path=plan_path, form=form):
            with open(path, "w", encoding="utf-8") as f:
                f.write(f"name: p\nbrick: {{length: {form}, width: 0.0005, height: 0.012}}\nmortar_joint: 0.002\n"
                        "supply: [0.19, 0.0]\nwalls:\n  - {points: [[-50.0, 0.0], [50.0, 0.0]]}\n")  # fmt: skip
            return load_plan(path)

        variants.append((f"plan brick length: {form}", lambda load=load_pl, want=want: check(
            load, lambda p: p.brick.length, want, lambda v: math.isfinite(v) and 0.01 <= v <= 10.0)))  # fmt: skip
    return variants


def main(seed: int = 0) -> int:
    signal.signal(signal.SIGALRM, _alarm)
    np.random.default_rng(seed)
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    slowest: dict[str, float] = collections.defaultdict(float)
    bad_lines = []
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)  # default --out folders land here
        paths = _special_paths(folder)
        before = _fingerprint(paths)
        dev_null = os.stat("/dev/null")
        for family, variants in (("arguments", _argument_variants(folder)), ("paths", _path_variants(folder, paths))):
            for description, argv in variants:
                outcome, seconds, detail = _run_cli(argv)
                after = _fingerprint(paths)
                replaced = [name for name in before if before[name] is not None and after[name] != before[name]]
                if replaced or not stat.S_ISCHR(os.stat("/dev/null").st_mode) or (
                        os.stat("/dev/null").st_ino != dev_null.st_ino):  # fmt: skip
                    outcome, detail = "replaced a special file", f"{replaced}"
                    before = after
                counts[family][outcome] += 1
                if outcome == "refused":  # the slowest refusal of malformed input (the model's are apart)
                    slowest[family] = max(slowest[family], seconds)
                if outcome not in ("refused", "ran"):
                    bad_lines.append(f"  {family}: {description}: {outcome} ({seconds:.2f} s): {detail}")
        from cdpr_drake.common.errors import CdprError

        for description, call in _loader_variants(paths):
            t0 = time.perf_counter()
            try:
                call()
                outcome, detail = "ran", ""
            except CdprError as e:
                outcome, detail = "refused", str(e)
            except Exception as e:  # noqa: BLE001
                outcome, detail = "internal", f"{type(e).__name__}: {e}"[:160]
            seconds = time.perf_counter() - t0
            if outcome == "refused" and seconds > SLOW_S:
                outcome = "slow refusal"
            if outcome == "refused" and "\n" in detail:
                outcome = "internal"  # a refusal is one line
            after = _fingerprint(paths)
            if any(before[name] is not None and after[name] != before[name] for name in before):
                outcome = "replaced a special file"
            counts["loaders"][outcome] += 1
            if outcome == "refused":
                slowest["loaders"] = max(slowest["loaders"], seconds)
            if outcome not in ("refused", "ran"):
                bad_lines.append(f"  loaders: {description}: {outcome} ({seconds:.2f} s): {detail[:160]}")
        for description, check in _reading_variants(folder):
            t0 = time.perf_counter()
            try:
                outcome, detail = check()
            except Exception as e:  # noqa: BLE001
                outcome, detail = "internal", f"{type(e).__name__}: {e}"[:160]
            counts["readings"][outcome] += 1
            slowest["readings"] = max(slowest["readings"], time.perf_counter() - t0)
            if outcome != "agrees":
                bad_lines.append(f"  readings: {description}: {outcome}: {detail}")
        paths["_socket"].close()  # type: ignore[attr-defined]
        os.chmod(os.path.join(folder, "read_only"), 0o755)
        os.chdir(ROOT)
    kinds = ["refused", "refused by the model", "ran", "agrees", "differs", "internal", "hang", "slow refusal",
             "replaced a special file"]  # fmt: skip
    print(
        f"{'family':<11}{'variants':>9}" + "".join(f"{k:>{max(9, len(k) + 2)}}" for k in kinds) + f"{'slowest s':>11}"
    )
    total: collections.Counter = collections.Counter()
    for family, c in counts.items():
        total.update(c)
        print(f"{family:<11}{sum(c.values()):>9}" + "".join(f"{c[k]:>{max(9, len(k) + 2)}}" for k in kinds)
              + f"{slowest[family]:>11.2f}")  # fmt: skip
    print(f"{'all':<11}{sum(total.values()):>9}" + "".join(f"{total[k]:>{max(9, len(k) + 2)}}" for k in kinds))
    for line in bad_lines:
        print(line)
    return 1 if any(total[k] for k in kinds[4:]) else 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:2])))
