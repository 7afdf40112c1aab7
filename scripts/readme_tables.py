#!/usr/bin/env python3
"""Print the README's measured tables from a results folder, so no figure is typed by hand.

Reads what ``bash scripts/bench.sh`` writes (``RESULTS/lasa.json``, the per-run JSON files
of the suite under ``RESULTS/suite/`` and ``RESULTS/machine.json``) and prints, in
markdown: the LASA table per method, the worst shapes per column, the suite table per
task, teacher and arm, and the machine and its load while the figures were measured.

Usage:
    python scripts/readme_tables.py [RESULTS_DIR]     # default: results
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{v:.0%}"


def lasa_tables(doc: dict[str, Any]) -> list[str]:
    """The per-method LASA table and the worst shapes of the first (learned) method."""
    out = [
        "| method | success ID | success OOD | MRD ID | MRD OOD | DTW | held-out MSE (median) "
        "| points kept | learning (mean, max) | query |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method, s in doc["summary"].items():
        learn = (
            "-"
            if s["learn_s_mean"] == 0
            else f"{s['learn_s_mean'] * 1e3:.0f} ms ({s['learn_s_max'] * 1e3:.0f})"
        )
        out.append(
            f"| {method} | {_pct(s['success_rate_id'])} | {_pct(s['success_rate_ood'])} | "
            f"{s['mean_reference_distance_id']:.4f} | {s['mean_reference_distance_ood']:.4f} | "
            f"{s['dtw']:.3f} | {s['velocity_mse_heldout_median']:.4f} | "
            f"{s['points_kept_mean']:.0f} | {learn} | {s['query_us_mean']:.1f} us |"
        )
    first = next(iter(doc["summary"]))
    rows = [r for r in doc["results"] if r["method"] == first]
    n = len(rows)

    def worst(key: str, get: Any, k: int) -> str:
        top = sorted(rows, key=get, reverse=True)[:k]
        return f"- worst {key} ({first}, {n} shapes): " + ", ".join(
            f"{r['shape']} {get(r):.3f}" for r in top
        )

    out += [
        "",
        worst("held-out MSE", lambda r: r["velocity_mse_heldout"], 4),
        worst("MRD OOD", lambda r: r["mean_reference_distance"]["ood"], 4),
        worst("MRD ID", lambda r: r["mean_reference_distance"]["id"], 4),
        f"- whole benchmark: {doc['wall_s']:.0f} s wall time",
    ]
    return out


def suite_table(runs: list[dict[str, Any]]) -> list[str]:
    """One row per task, teacher and arm over the seeds found."""
    from envs.commands.suite import summarise_suite

    rows = summarise_suite(runs)
    out = [
        "| task | teacher | arm | seeds | runs successful | episodes to success | "
        "evaluation success | teacher time | points kept |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    order = sorted(rows, key=lambda r: (r["task"], r["teacher"] == "none", r["teacher"], r["arm"]))
    for r in order:
        ets = r["episodes_to_success_mean"]
        out.append(
            f"| {r['task']} | {r['teacher']} | {r['arm']} | {r['runs']} | "
            f"{_pct(r['success_rate'])} | {'-' if ets is None else f'{ets:.1f}'} | "
            f"{_pct(r['evaluation_success_rate'])} | {r['correction_time_s_mean']:.1f} s | "
            f"{r['points_kept_mean']:.0f} |"
        )
    wall = sum(r["timings"]["total_s"] for r in runs)
    out += ["", f"- {len(runs)} runs, {wall:.0f} s of run time in all"]
    return out


def main(argv: list[str]) -> int:
    results = Path(argv[1] if len(argv) > 1 else "results")
    if not results.is_dir():
        print(f"readme_tables: {results} is not a folder (run bash scripts/bench.sh first)")
        return 2
    machine = results / "machine.json"
    if machine.is_file():
        m = json.loads(machine.read_text())
        print(
            f"Measured {m.get('date', '?')} on {m.get('cores', '?')} cores; load average "
            f"{m.get('load_before', '?')} before and {m.get('load_after', '?')} after the run "
            f"(main job wall time {m.get('wall_s', '?')} s)."
        )
        print()
    lasa = results / "lasa.json"
    if lasa.is_file():
        print("\n".join(lasa_tables(json.loads(lasa.read_text()))))
        print()
    runs = []
    for p in sorted((results / "suite").glob("*.json")):
        doc = json.loads(p.read_text())
        if isinstance(doc, dict) and "task" in doc and "episodes" in doc:
            runs.append(doc)
    if runs:
        print("\n".join(suite_table(runs)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
