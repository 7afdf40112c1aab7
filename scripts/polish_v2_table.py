#!/usr/bin/env python3
"""Print the measured polish-v2 table of docs/tasks.md from suite result stores.

Reads every ``polish-v2*.json`` run record in the given folders (written by
``lmds-bench suite --tasks polish-v2 ... --out DIR``) and prints, per arm, teacher and
controller mode: seeds, converged, solved, mean evaluation success, episodes to
convergence, teacher time, points kept, the evaluation's mean and max force error, its
time out of contact, and the wall time per run; then the rates
``tests/envs/test_regression.py`` measures, as JSON, per (arm, teacher, mode).

Usage:
    python scripts/polish_v2_table.py DIR [DIR ...]
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

TEACHERS = ("perfect", "noisy", "late", "none")


def _records(folders: list[str]) -> list[dict[str, Any]]:
    out = []
    for folder in folders:
        for path in sorted(Path(folder).glob("polish-v2*.json")):
            doc = json.loads(path.read_text())
            if doc.get("task") == "polish-v2" and "converged" in doc:
                out.append(doc)
    return out


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _fmt(v: float | None, spec: str) -> str:
    return "–" if v is None else format(v, spec)


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The table's figures over the runs of one (arm, teacher, mode)."""
    ets = [r["episodes_to_success"] for r in runs if r["episodes_to_success"] is not None]
    ev = [e for r in runs for e in r["evaluation"]]
    fe_mean = [e["metrics"]["force_error_mean_n"] for e in ev]
    fe_max = [e["metrics"]["force_error_max_n"] for e in ev]
    lost = [e["metrics"]["out_of_contact_s"] for e in ev]
    return {
        "seeds": len(runs),
        "success_rate": float(np.mean([r["success"] for r in runs])),
        "converged": float(np.mean([r["converged"] for r in runs])),
        "solved_rate": float(np.mean([r["solved"] for r in runs])),
        "evaluation_success_rate": float(np.mean([r["evaluation_success_rate"] for r in runs])),
        "episodes_to_success_mean": _mean(ets),
        "teacher_s": float(np.mean([r["correction_time_s"] for r in runs])),
        "points": float(np.mean([r["points_kept"] for r in runs])),
        "force_error_mean_n": _mean([v for v in fe_mean if v is not None]),
        "force_error_max_n": max((v for v in fe_max if v is not None), default=None),
        "out_of_contact_s": _mean(lost),
        "wall_s": float(np.mean([r["timings"]["total_s"] for r in runs])),
    }


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in _records(argv):
        groups[(r["arm"], r["teacher"], r["config"]["control_mode"])].append(r)
    order = sorted(groups, key=lambda k: (k[2], k[0] != "wam", TEACHERS.index(k[1])))
    print(
        "| arm | mode | teacher | seeds | converged | solved | eval | episodes | teacher [s] "
        "| points | force error mean [N] | force error max [N] | out of contact [s] "
        "| wall per run [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    rates = {}
    for key in order:
        s = summarise(groups[key])
        arm, teacher, mode = key
        print(
            f"| {arm} | {mode} | {teacher} | {s['seeds']} | {s['converged']:.0%} "
            f"| {s['solved_rate']:.0%} | {s['evaluation_success_rate']:.0%} "
            f"| {_fmt(s['episodes_to_success_mean'], '.1f')} | {s['teacher_s']:.1f} "
            f"| {s['points']:.0f} | {_fmt(s['force_error_mean_n'], '.2f')} "
            f"| {_fmt(s['force_error_max_n'], '.2f')} | {_fmt(s['out_of_contact_s'], '.3f')} "
            f"| {s['wall_s']:.0f} |"
        )
        rates["/".join(key)] = {
            k: s[k]
            for k in (
                "success_rate",
                "solved_rate",
                "evaluation_success_rate",
                "episodes_to_success_mean",
            )
        }
    print()
    print(json.dumps(rates, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
