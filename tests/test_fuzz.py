"""Every loader against malformed bytes: a clean one-line error or a valid result, never a traceback or a hang.

Per file kind (robot, waypoint, plan and settings YAML, DXF, CASPR bodies and
cables XML, calibration CSV) at least 300 variants a run, from
:mod:`cdpr_drake.testing.fuzz`: byte flips and insertions (non-UTF-8 bytes, NULs),
truncations and deletions, scalars replaced by huge integers, 1e400, NaN,
booleans and strings where numbers go, and for YAML alias bombs, nesting 500
deep, duplicate keys and Python tags. The seed changes with
``CDPR_FUZZ_SEED`` (CI runs the default; a study can run many).
"""

from __future__ import annotations

import collections
import os

import numpy as np
import pytest

from cdpr_drake.testing import fuzz

VARIANTS = 320
SEED = int(os.environ.get("CDPR_FUZZ_SEED", "14"))


@pytest.fixture(scope="module")
def kinds(tmp_path_factory):
    return fuzz.file_kinds(str(tmp_path_factory.mktemp("fuzz")))


@pytest.mark.parametrize(
    "kind",
    [
        "robot YAML",
        "waypoint YAML",
        "plan YAML",
        "settings YAML",
        "DXF drawing",
        "CASPR bodies XML",
        "CASPR cables XML",
        "calibration CSV",
    ],
)
def test_loader_gives_a_result_or_one_clean_error_line(kinds, kind, tmp_path):
    if kind not in kinds:
        pytest.skip(f"{kind}: its optional reader (ezdxf, the dxf extra) is not installed")
    spec = kinds[kind]
    rng = np.random.default_rng([SEED, list(kinds).index(kind)])
    counts: collections.Counter = collections.Counter()
    findings = []
    slowest = 0.0
    for description, data in fuzz.variants(spec.seed, rng, VARIANTS, spec.yaml):
        outcome = fuzz.run_loader(spec.load, str(tmp_path / "input"), data)
        counts[outcome.kind] += 1
        slowest = max(slowest, outcome.seconds)
        if outcome.kind not in ("ok", "error"):
            findings.append(f"{description}: {outcome.kind}: {outcome.detail}")
    print(f"{kind}: {sum(counts.values())} variants {dict(counts)}, slowest {slowest:.3f} s")
    assert not findings, f"{len(findings)} of {VARIANTS} variants escaped:\n" + "\n".join(findings[:10])
    assert counts["error"] > VARIANTS // 2  # the variants are hostile: most must be refused
    assert slowest < 5.0


def test_the_seed_files_themselves_load(kinds, tmp_path):
    for kind, spec in kinds.items():
        outcome = fuzz.run_loader(spec.load, str(tmp_path / "input"), spec.seed)
        assert outcome.kind == "ok", f"{kind}: {outcome.detail}"


def test_every_loader_refuses_a_fifo_a_device_and_a_folder_at_once(kinds, tmp_path):
    """Reading a FIFO with no writer blocks forever and /dev/zero never ends: each is refused, unread."""
    specials = fuzz.special_files(str(tmp_path))
    assert "a FIFO" in specials
    for kind, spec in kinds.items():
        for what, path in specials.items():
            try:
                spec.load(path)
            except fuzz.CdprError as e:
                assert "\n" not in str(e) and path in str(e), f"{kind}, {what}: {e}"
            else:
                pytest.fail(f"{kind} read {what} ({path})")


@pytest.mark.slow
def test_robot_files_with_physical_fields_at_the_edges_of_their_ranges_simulate_or_are_refused_cleanly(tmp_path):
    """Each field at its range's ends, its least positive value, just beyond and 1e-300, through a 0.05 s
    simulation of the default move (12 of the 70 variants a run; benchmarks/fuzz_loaders.py runs them all)."""
    from cdpr_drake.model.robot import CableRobot

    variants = list(fuzz.extreme_robot_files(CableRobot.preset("seed")))
    rng = np.random.default_rng(SEED)
    picked = [variants[i] for i in rng.choice(len(variants), 12, replace=False)]
    findings = []
    for description, data in picked:
        outcome = fuzz.run_loader(fuzz.simulate_briefly, str(tmp_path / "robot.yaml"), data, timeout=60.0)
        if outcome.kind not in ("ok", "error"):
            findings.append(f"{description}: {outcome.kind}: {outcome.detail}")
    assert not findings, "\n".join(findings)
