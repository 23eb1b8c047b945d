"""Signals at random times into `sweep`, `simulate` and `build`: is any signal lost?

Run: .venv/bin/python benchmarks/fuzz_signals.py [runs] [seed]   (default 100 runs, seed 0)

Each run starts one command as its own process, waits a random time (0.2 s to 7 s, so the signal lands
in the start-up, the imports, the design, the simulation, the Dask cluster's start or the writing), and
sends SIGINT, SIGTERM or SIGHUP if the process is still running (checked with ``waitid(WNOWAIT)``, so a
process that has just exited is never signalled). A signal is **lost** when the process then exits
with anything but 128 + N (or dies by the signal itself: returncode -N, which a shell reports as 128 + N
too). The table gives, per command and signal, the runs, the signals sent, the exits by signal, the lost
ones and the slowest exit after the signal.
"""

from __future__ import annotations

import collections
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

SWEEP = """name: fuzz_signals
job: simulate
robot: seed
seed: 0
runs: 6
vary:
  plant.ea_error: {uniform: [-0.1, 0.1]}
metrics: [rms_position_error_m]
"""
PLAN = """name: wall
brick: {length: 0.040, width: 0.019, height: 0.012}
mortar_joint: 0.002
supply: [0.19, 0.0]
layers: 1
walls:
  - {points: [[-0.1, 0.0], [0.1, 0.0]]}
"""
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _commands(folder: str) -> dict[str, list[str]]:
    sweep, plan = os.path.join(folder, "sweep.yaml"), os.path.join(folder, "plan.yaml")
    with open(sweep, "w", encoding="utf-8") as f:
        f.write(SWEEP)
    with open(plan, "w", encoding="utf-8") as f:
        f.write(PLAN)
    return {
        "sweep": ["sweep", sweep, "--workers", "2"],
        "simulate": ["simulate"],
        "build": ["build", "--plan", plan],
    }


def _running(pid: int) -> bool:
    """True while ``pid`` has not exited (an exited child not yet reaped is not running)."""
    return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None


def main(runs: int = 100, seed: int = 0) -> int:
    rng = np.random.default_rng(seed)
    rows: dict[tuple[str, str], collections.Counter] = collections.defaultdict(collections.Counter)
    slowest: dict[tuple[str, str], float] = collections.defaultdict(float)
    lost_lines = []
    with tempfile.TemporaryDirectory() as folder:
        commands = _commands(folder)
        names = sorted(commands)
        for run in range(runs):
            name = names[run % len(names)]
            sig = SIGNALS[int(rng.integers(len(SIGNALS)))]
            delay = float(rng.uniform(0.2, 7.0))
            out = os.path.join(folder, f"out-{run}")
            args = [sys.executable, "-m", "cdpr_drake", *commands[name], "--out", out]
            proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            time.sleep(delay)
            key = (name, sig.name)
            rows[key]["runs"] += 1
            sent_at = None
            if _running(proc.pid):
                proc.send_signal(sig)
                sent_at = time.perf_counter()
                rows[key]["sent"] += 1
            try:
                _, err = proc.communicate(timeout=180)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err = proc.communicate()
                rows[key]["hung"] += 1
                lost_lines.append(f"  run {run}: {name} {sig.name} at {delay:.2f} s: no exit within 180 s")
                continue
            if sent_at is None:
                continue
            slowest[key] = max(slowest[key], time.perf_counter() - sent_at)
            # 128 + N: the command's own exit; -N: killed by the signal itself, in the last moments of the
            # interpreter's exit, when Python has put the default handlers back (a shell sees 128 + N alike).
            if proc.returncode in (128 + sig, -sig):
                rows[key]["by signal"] += 1
            else:
                rows[key]["lost"] += 1
                last = (err or "").strip().splitlines()[-1:] or [""]
                lost_lines.append(
                    f"  run {run}: {name} {sig.name} at {delay:.2f} s: exit {proc.returncode} ({last[0][:120]})"
                )
            print(f"run {run + 1}/{runs}: {name} {sig.name} at {delay:.2f} s -> exit {proc.returncode}", flush=True)
    print(
        f"\n{'command':<10}{'signal':<9}{'runs':>6}{'sent':>6}{'128+N':>7}{'lost':>6}{'hung':>6}{'slowest exit s':>16}"
    )
    for (name, sig_name), c in sorted(rows.items()):
        print(
            f"{name:<10}{sig_name:<9}{c['runs']:>6}{c['sent']:>6}{c['by signal']:>7}{c['lost']:>6}{c['hung']:>6}"
            f"{slowest[(name, sig_name)]:>16.2f}"
        )
    total = collections.Counter()
    for c in rows.values():
        total.update(c)
    print(f"{'all':<19}{total['runs']:>6}{total['sent']:>6}{total['by signal']:>7}{total['lost']:>6}{total['hung']:>6}")
    for line in lost_lines:
        print(line)
    return 1 if total["lost"] or total["hung"] else 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:3])))
