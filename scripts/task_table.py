"""Print a per-task, per-arm, per-teacher table of result stores (one JSON per run).

    lmds-bench suite --tasks reach-obstacle-v2 --teachers perfect,noisy,late,none \\
        --seeds 0-9 --out results/v2
    .venv/bin/python scripts/task_table.py results/v2 [MORE...] \\
        [--metric eval_force_error_mean_n_mean ...]

One row per task, arm and teacher (and learner, when the store holds more than one) over
the runs found (``run_status == "ok"``; others are counted in *failed*): seeds, loop
converged, solved (converged and the held-out evaluation mostly successful), evaluation
success (mean), episodes to convergence (mean over the converged runs), teacher time
(mean [s]), points kept (mean), unabsorbed corrections (mean per run) and, per
``--metric NAME``, the mean over the runs of ``metrics[NAME]`` (the evaluation's figure).
The figures come from :func:`envs.outputs.report_learners.figures`, as in the report.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from envs.outputs.report_learners import figures, learner_of

TEACHERS = ("perfect", "noisy", "late", "none")


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{v:.0%}"


def _num(v: float | None, spec: str = ".1f") -> str:
    return "–" if v is None else format(v, spec)


def _metric(rs: list[dict[str, Any]], name: str) -> float | None:
    vals = [r.get("metrics", {}).get(name) for r in rs]
    vals = [float(v) for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return float(np.mean(vals)) if vals else None


def table(records: list[dict[str, Any]], metrics: tuple[str, ...] = ()) -> str:
    """The markdown table of the records (see the module docstring)."""
    with_learner = len({learner_of(r) for r in records}) > 1
    groups: dict[tuple[str, str, str, str], list[dict[str, Any]]] = defaultdict(list)
    failed: dict[tuple[str, str, str, str], int] = defaultdict(int)
    for r in records:
        key = (str(r["task"]), str(r["arm"]), str(r["teacher"]), learner_of(r))
        if r.get("run_status", "ok") == "ok":
            groups[key].append(r)
        else:
            failed[key] += 1
    rank = {t: i for i, t in enumerate(TEACHERS)}
    keys = sorted(set(groups) | set(failed), key=lambda k: (k[0], k[1], rank.get(k[2], 9), k))
    head = ["task", "arm", "teacher"] + (["learner"] if with_learner else [])
    head += ["seeds", "failed", "converged", "solved", "eval", "episodes", "corr [s]"]
    head += ["points", "unabsorbed", *metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key in keys:
        rs = groups.get(key, [])
        f = figures(rs) if rs else {}
        ets = [r["episodes_to_success"] for r in rs if r.get("episodes_to_success") is not None]
        unabsorbed = [r.get("unabsorbed_corrections") for r in rs]
        unabsorbed = [float(u) for u in unabsorbed if isinstance(u, (int, float))]
        row = [key[0], key[1], key[2]] + ([key[3]] if with_learner else [])
        row += [
            str(len(rs)),
            str(failed.get(key, 0)),
            _pct(f.get("loop converged")),
            _pct(f.get("solved")),
            _pct(f.get("eval. success")),
            _num(float(np.mean(ets)) if ets else None),
            _num(f.get("teacher time")),
            _num(f.get("points kept"), ".0f"),
            _num(float(np.mean(unabsorbed)) if unabsorbed else None),
        ]
        row += [_num(_metric(rs, m), ".3g") for m in metrics]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def load(store: Path) -> list[dict[str, Any]]:
    """Every run record (a JSON object with ``task``, ``arm`` and ``teacher``) under ``store``."""
    out = []
    for path in sorted(store.rglob("*.json")):
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(doc, dict) and {"task", "arm", "teacher"} <= doc.keys():
            out.append(doc)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("store", type=Path, nargs="+", help="folders of run JSON files (sweep stores)")
    p.add_argument("--metric", action="append", default=[], help="a metrics key to average")
    p.add_argument("--tasks", default="", help="comma-separated tasks to keep (default all)")
    args = p.parse_args(argv)
    for store in args.store:
        if not store.is_dir():
            p.error(f"{store} is not a folder")
    records = [r for store in args.store for r in load(store)]
    if args.tasks:
        keep = set(args.tasks.split(","))
        records = [r for r in records if r["task"] in keep]
    if not records:
        p.error(f"no run records in {', '.join(map(str, args.store))}")
    print(table(records, tuple(args.metric)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
