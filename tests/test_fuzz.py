"""Every loader against malformed bytes: a clean one-line error or a valid result, never a traceback or a hang.

Per file kind (robot, waypoint, plan and settings YAML, DXF, CASPR bodies and
cables XML, calibration CSV) at least 300 variants a run, from
:mod:`cdpr_drake.fuzz`: byte flips and insertions (non-UTF-8 bytes, NULs),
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

from cdpr_drake import fuzz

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
