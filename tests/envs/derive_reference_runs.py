#!/usr/bin/env python3
"""Regenerate ``reference_runs.json`` (beside this file): four seeded runs, figure for figure.

Each reference run is one ``run_task`` call with the perfect teacher and the task's default
config (what ``lmds-bench run TASK --arm ARM --seed SEED`` does). The file keeps the whole
result document except the wall-clock ``timings`` and the installed ``versions``: per
episode (training and evaluation) success, failure, duration, steps, interventions,
correction time and pairs, points added and kept, tracking errors and every task metric,
and the run's aggregate metrics. ``tests/envs/test_reference_runs.py`` re-runs the four
and asserts exact equality, so a refactoring that changes any number fails.

Usage:
    python tests/envs/derive_reference_runs.py            # run all four, write the file
    python tests/envs/derive_reference_runs.py --check    # run all four, compare with the file
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

DEFAULT_OUT = Path(__file__).resolve().with_name("reference_runs.json")

#: (task, arm, seed), all with the perfect teacher and the default config.
RUNS: tuple[tuple[str, str, int], ...] = (
    ("reach-obstacle-v1", "wam", 0),
    ("reach-obstacle-v1", "kuka", 2),
    ("polish-v1", "kuka", 0),
    ("lasa-arm-v1", "kuka", 0),
)
TEACHER = "perfect"
#: result keys that hold wall-clock figures or the environment, not the run's outcome,
#: and the learner fields, which are newer than the references (all four are the default
#: ``gpmds`` learner; :func:`derive` checks that).
EXCLUDED = ("timings", "versions", "learner", "learner_settings")


def run_key(task: str, arm: str, seed: int) -> str:
    """The key of one reference run in the file, e.g. ``"polish-v1/kuka/seed0"``."""
    return f"{task}/{arm}/seed{seed}"


def reference_record(result: dict[str, Any]) -> dict[str, Any]:
    """The deterministic part of a result document, as it reads back from JSON.

    The JSON round trip turns tuples into lists and keeps every float exactly (Python
    writes floats with ``repr``, which reads back to the same double).
    """
    kept = {k: v for k, v in result.items() if k not in EXCLUDED}
    return json.loads(json.dumps(kept, allow_nan=False))


def derive(task: str, arm: str, seed: int) -> tuple[dict[str, Any], float]:
    """Run one reference run; its record and its wall time [s]."""
    from envs.teaching.loop import run_task

    t0 = time.perf_counter()
    result = run_task(task, arm, seed, TEACHER).to_dict()
    if result["learner"] != "gpmds":
        raise RuntimeError(f"the references are of the gpmds learner, got {result['learner']!r}")
    return reference_record(result), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    """Run the reference runs; write (or with ``--check`` compare) the file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the reference file")
    parser.add_argument("--check", action="store_true", help="compare, do not write")
    args = parser.parse_args(argv)

    runs: dict[str, Any] = {}
    for task, arm, seed in RUNS:
        record, wall = derive(task, arm, seed)
        runs[run_key(task, arm, seed)] = record
        print(f"{run_key(task, arm, seed)}: {wall:.1f} s", file=sys.stderr)
    doc = {
        "about": (
            "Reference runs (perfect teacher, default config) pinned by "
            "tests/envs/test_reference_runs.py; regenerate with "
            "tests/envs/derive_reference_runs.py. Timings and versions are left out."
        ),
        "teacher": TEACHER,
        "runs": runs,
    }
    if args.check:
        old = json.loads(args.out.read_text())
        bad = [k for k in runs if old["runs"].get(k) != runs[k]]
        if bad:
            print(f"differ from {args.out}: {', '.join(bad)}", file=sys.stderr)
            return 1
        print(f"all {len(runs)} runs equal {args.out}", file=sys.stderr)
        return 0
    from envs.outputs.results import write_json_atomic

    write_json_atomic(args.out, doc)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
