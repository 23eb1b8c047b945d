"""Every file loader against malformed bytes: how many variants, how many clean errors, any escape.

Run: .venv/bin/python benchmarks/fuzz_loaders.py [variants per kind per seed] [seeds]
(default 1000 and 5: 5000 variants per file kind). The variants come from
:mod:`cdpr_drake.testing.fuzz`; an escape is any exception other than a one-line
CdprError ("crash"), a call over 20 s ("hang") or a multi-line message.
"""

from __future__ import annotations

import collections
import sys
import tempfile

import numpy as np

from cdpr_drake.testing import fuzz


def main(per_seed: int = 1000, seeds: int = 5) -> None:
    with tempfile.TemporaryDirectory() as workdir:
        kinds = fuzz.file_kinds(workdir)
        print(f"{'file kind':<20}{'variants':>9}{'loaded':>8}{'clean errors':>13}{'escapes':>9}{'slowest s':>11}")
        for index, (name, spec) in enumerate(kinds.items()):
            counts: collections.Counter = collections.Counter()
            slowest = 0.0
            examples = []
            for seed in range(seeds):
                rng = np.random.default_rng([1000 + seed, index])
                for description, data in fuzz.variants(spec.seed, rng, per_seed, spec.yaml):
                    outcome = fuzz.run_loader(spec.load, f"{workdir}/input", data)
                    counts[outcome.kind] += 1
                    slowest = max(slowest, outcome.seconds)
                    if outcome.kind not in ("ok", "error"):
                        examples.append(f"  {name}: {description}: {outcome.kind}: {outcome.detail[:160]}")
            escapes = sum(v for k, v in counts.items() if k not in ("ok", "error"))
            print(
                f"{name:<20}{sum(counts.values()):>9}{counts['ok']:>8}{counts['error']:>13}{escapes:>9}{slowest:>11.3f}"
            )
            for line in examples[:5]:
                print(line)
        _extremes_and_specials(kinds, workdir)


def _extremes_and_specials(kinds: dict, workdir: str) -> None:
    """Robot files with each physical field at the edges of its range, each simulated for 0.05 s on the
    defaults (seed and the user-kind example robot); then every loader against non-regular files."""
    from cdpr_drake.model.robot import CableRobot

    for robot in (CableRobot.preset("seed"), CableRobot.from_yaml("examples/robot_minimal.yaml")):
        counts: collections.Counter = collections.Counter()
        slowest, examples = 0.0, []
        for description, data in fuzz.extreme_robot_files(robot):
            outcome = fuzz.run_loader(fuzz.simulate_briefly, f"{workdir}/robot.yaml", data, timeout=60.0)
            counts[outcome.kind] += 1
            slowest = max(slowest, outcome.seconds)
            if outcome.kind not in ("ok", "error"):
                examples.append(f"  {description}: {outcome.kind}: {outcome.detail[:160]}")
        escapes = sum(v for k, v in counts.items() if k not in ("ok", "error"))
        name = f"{robot.name} extremes sim"[:19]
        print(f"{name:<20}{sum(counts.values()):>9}{counts['ok']:>8}{counts['error']:>13}{escapes:>9}{slowest:>11.3f}")
        for line in examples[:5]:
            print(line)
    specials = fuzz.special_files(workdir)
    refused = total = 0
    for spec in kinds.values():
        for path in specials.values():
            total += 1
            outcome = fuzz.run_loader(lambda _p, path=path, spec=spec: spec.load(path), f"{workdir}/unused", b"")
            refused += outcome.kind == "error"
    print(f"non-regular files: {refused} of {total} refused cleanly ({', '.join(specials)}, for every loader)")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
