#!/usr/bin/env python3
"""Print the measured lasa-arm-v2 tables of docs/tasks.md from run result files.

Reads every run JSON (the documents ``lmds-bench run --json`` or the suite store write) in
the folders given and prints, in markdown: one row per task, arm and teacher (runs,
converged, solved, mean evaluation success, mean training episodes, mean episodes to
convergence, mean teacher time, mean points kept), then with ``--per-run`` one line per
run (seed, shape, converged, solved, evaluation passes, the worst evaluation distance).

Usage:
    python scripts/lasa_v2_table.py DIR [DIR ...] [--per-run]
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any


def load_runs(folders: list[str]) -> list[dict[str, Any]]:
    """The run documents (dicts with ``task`` and ``episodes``) in the folders, sorted."""
    runs = []
    for folder in folders:
        for p in sorted(Path(folder).glob("*.json")):
            doc = json.loads(p.read_text())
            if isinstance(doc, dict) and "task" in doc and "episodes" in doc:
                runs.append(doc)
    return sorted(runs, key=lambda r: (r["task"], r["arm"], r["teacher"], r["seed"]))


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _fmt(v: float | None, spec: str) -> str:
    return "–" if v is None else format(v, spec)


def summary_table(runs: list[dict[str, Any]]) -> list[str]:
    """One markdown row per (task, arm, teacher)."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        groups[(r["task"], r["arm"], r["teacher"])].append(r)
    order = ("perfect", "noisy", "late", "none")
    out = [
        "| task | arm | teacher | runs | converged | solved | eval | episodes | "
        "to converge | teacher time [s] | points |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key in sorted(groups, key=lambda k: (k[0], k[1], order.index(k[2]))):
        rs = groups[key]
        n = len(rs)
        conv = [r["episodes_to_success"] for r in rs if r["episodes_to_success"] is not None]
        out.append(
            f"| {key[0]} | {key[1]} | {key[2]} | {n} | "
            f"{sum(r['converged'] for r in rs)}/{n} | {sum(r['solved'] for r in rs)}/{n} | "
            f"{_fmt(_mean([r['evaluation_success_rate'] for r in rs]), '.0%')} | "
            f"{_fmt(_mean([r['metrics']['train_episodes'] for r in rs]), '.1f')} | "
            f"{_fmt(_mean(conv), '.1f')} | "
            f"{_fmt(_mean([r['correction_time_s'] for r in rs]), '.1f')} | "
            f"{_fmt(_mean([r['points_kept'] for r in rs]), '.0f')} |"
        )
    return out


def per_run(runs: list[dict[str, Any]]) -> list[str]:
    """One line per run: seed, shape, outcome, evaluation passes, worst distance."""
    out = []
    for r in runs:
        ev = r["evaluation"]
        rel = [e["metrics"].get("symmetric_distance_rel") for e in ev]
        worst = max((v for v in rel if v is not None), default=None)
        out.append(
            f"- {r['arm']} {r['teacher']} seed {r['seed']} {r['geometry'].get('shape')}: "
            f"converged {r['converged']}, solved {r['solved']}, eval "
            f"{sum(e['success'] for e in ev)}/{len(ev)}, worst distance "
            f"{_fmt(worst, '.3f')} of the extent"
        )
    return out


def main(argv: list[str]) -> int:
    folders = [a for a in argv[1:] if not a.startswith("--")]
    if not folders:
        print(__doc__)
        return 2
    runs = load_runs(folders)
    if not runs:
        print(f"lasa_v2_table: no run documents in {', '.join(folders)}")
        return 2
    print("\n".join(summary_table(runs)))
    if "--per-run" in argv:
        print()
        print("\n".join(per_run(runs)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
