"""CI regression of task success: each case runs a task on fast settings over several seeds.

The cases, their thresholds and the rates measured when they were set are kept in
``regression_thresholds.json`` next to this file. A case asserts

- ``min_converged_rate``: fraction of seeds whose incremental loop reached an episode that
  succeeded without intervention (``converged`` in the result), and
  ``min_evaluation_success_rate``: mean over the seeds of the held-out evaluation success
  rate, for the teacher-corrected cases;
- ``max_converged_rate`` / ``max_evaluation_success_rate`` for the baselines (the original
  DS with the ``none`` teacher must keep failing reach-obstacle and polish);
- ``min_solved_rate`` / ``max_solved_rate``: fraction of seeds whose run is ``solved``
  (converged and the held-out evaluation passed), used by the v2 cases.

Cases marked ``"slow": true`` run with ``-m slow``. CI runs ``-m "slow and not
measurement"``: one full-settings case per task and teacher, on the task's default arm
(reach-obstacle on WAM, polish and lasa-arm on KUKA); the v2 tasks' cases there run seeds
0-1 (reach-obstacle-v2 with the perfect and none teachers: 0-9), their thresholds from the
10-seed measurement (each seed's run is deterministic). Cases with ``"tier":
"measurement"`` (also slow) run only with ``-m measurement`` (not in CI): the v2 tasks'
thresholds over their 10 measured seeds, the full-settings cases of the other arm, and the
fast-settings cases of reach-obstacle-v1 and lasa-arm-v1, whose seed 0 the fast reference
runs pin exactly (their ids end with the seeds when there are fewer than 10). The fast
cases (no ``slow``) are polish-v1's and the v2 tasks'. To re-measure the rates
after a deliberate change: ``python tests/envs/test_regression.py [--all]`` rewrites the
``measured`` entries (thresholds are edited by hand).
"""

from __future__ import annotations

import json
import os
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from envs.provenance import drift_warning
from envs.sweep.job import execute
from lmds._parallel import map_ordered

THRESHOLDS = Path(__file__).with_name("regression_thresholds.json")


def _cases() -> list[dict[str, Any]]:
    return json.loads(THRESHOLDS.read_text())["cases"]


def _case_id(case: dict[str, Any]) -> str:
    shape = case["overrides"].get("shape")
    kind = "fast" if not case.get("slow") else case.get("tier", "full")
    name = f"{case['task']}-{case['arm']}-{case['teacher']}-{kind}"
    if kind == "measurement" and len(case["seeds"]) < 10:  # beside the 10-seed case
        name += f"-seeds{case['seeds'][0]}-{case['seeds'][-1]}"
    return name + (f"-{shape}" if shape else "")


WORKERS = max(1, min(2, os.cpu_count() or 1))
"""Seeds run side by side on this many spawned processes (each run is seeded alone, so the
numbers do not depend on it)."""


def measure(case: dict[str, Any]) -> dict[str, Any]:
    """Run a case over its seeds; its success rate, evaluation rate, episodes to success."""
    jobs = [
        {
            "task": case["task"],
            "arm": case["arm"],
            "seed": seed,
            "teacher": case["teacher"],
            "overrides": dict(case["overrides"]),
        }
        for seed in case["seeds"]
    ]
    if len(jobs) == 1:
        results = [execute(jobs[0])]
    else:
        results = [r for _, r in map_ordered(execute, jobs, min(WORKERS, len(jobs)))]
    ets = [
        r["episodes_to_convergence"] for r in results if r["episodes_to_convergence"] is not None
    ]
    return {
        "converged_rate": float(np.mean([r["converged"] for r in results])),
        "solved_rate": float(np.mean([r["solved"] for r in results])),
        "evaluation_success_rate": float(np.mean([r["evaluation_success_rate"] for r in results])),
        "episodes_to_convergence_mean": float(np.mean(ets)) if ets else None,
    }


def _params() -> list[Any]:
    out = []
    for case in _cases():
        marks = [pytest.mark.slow] if case.get("slow") else []
        if case.get("tier") == "measurement":
            marks.append(pytest.mark.measurement)
        out.append(pytest.param(case, id=_case_id(case), marks=marks))
    return out


def test_thresholds_file_is_consistent():
    cases = _cases()
    assert len({_case_id(c) for c in cases}) == len(cases)
    for case in cases:
        bounds = {k for k in case if k.startswith(("min_", "max_"))}
        assert bounds, f"{_case_id(case)} asserts nothing"
        measured = case["measured"]
        for key in bounds:
            rate = measured[key.removeprefix("min_").removeprefix("max_")]
            ok = rate >= case[key] if key.startswith("min_") else rate <= case[key]
            assert ok, f"{_case_id(case)}: the measured {key} does not meet its own threshold"
    # CI keeps a case of every task and teacher; the measurement tier is slow too
    ci = {(c["task"], c["teacher"]) for c in cases if c.get("tier") != "measurement"}
    assert {(c["task"], c["teacher"]) for c in cases} == ci
    for case in cases:
        if case.get("tier") == "measurement":
            assert case.get("slow"), _case_id(case)
            assert case["seeds"] == list(range(len(case["seeds"]))), _case_id(case)
    baselines = {(c["task"], c["teacher"]) for c in cases if "max_converged_rate" in c}
    assert {("reach-obstacle-v1", "none"), ("polish-v1", "none")} <= baselines


DRIFT = drift_warning()
"""None on the measured set-up (the lock, Python 3.11), else what differs."""


@pytest.mark.parametrize("case", _params())
def test_task_success_meets_the_thresholds(case):
    if DRIFT:  # the thresholds were measured on the lock: say so beside any failure
        warnings.warn(DRIFT, UserWarning, stacklevel=1)
    got = measure(case)
    name = _case_id(case)
    note = f" ({DRIFT})" if DRIFT else ""
    for key in ("converged_rate", "evaluation_success_rate", "solved_rate"):
        if f"min_{key}" in case:
            assert got[key] >= case[f"min_{key}"], f"{name}: {key} {got[key]:.2f} fell below{note}"
        if f"max_{key}" in case:
            assert got[key] <= case[f"max_{key}"], f"{name}: {key} {got[key]:.2f} rose above{note}"


if __name__ == "__main__":  # re-measure: python tests/envs/test_regression.py [--all]
    doc = json.loads(THRESHOLDS.read_text())
    for case in doc["cases"]:
        if case.get("slow") and "--all" not in sys.argv:
            continue
        case["measured"] = measure(case)
        print(_case_id(case), case["measured"], flush=True)
    THRESHOLDS.write_text(json.dumps(doc, indent=2) + "\n")
