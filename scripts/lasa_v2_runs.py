#!/usr/bin/env python3
"""List lasa-arm-v2 runs one per line: the shape each seed drew and how its run went.

The per-task table comes from ``scripts/task_table.py``; this lists, for every run JSON in
the folders given (a suite store, or ``lmds-bench run --json`` files), the arm, teacher,
seed, shape, whether the loop converged and the run is solved, the evaluation starts
passed, and the worst evaluation distance (symmetric mean distance / the shape's extent).

Usage:
    python scripts/lasa_v2_runs.py DIR [DIR ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def load_runs(folders: list[str]) -> list[dict[str, Any]]:
    """The lasa-arm-v2 run documents in the folders, sorted by arm, teacher, shape, seed."""
    runs = []
    for folder in folders:
        for p in sorted(Path(folder).glob("*.json")):
            doc = json.loads(p.read_text())
            if isinstance(doc, dict) and doc.get("task") == "lasa-arm-v2" and "episodes" in doc:
                runs.append(doc)
    return sorted(runs, key=lambda r: (r["arm"], r["teacher"], r["geometry"]["shape"], r["seed"]))


def line(r: dict[str, Any]) -> str:
    """One run as a markdown list item."""
    ev = r["evaluation"]
    rel = [e["metrics"].get("symmetric_distance_rel") for e in ev]
    worst = max((v for v in rel if v is not None), default=None)
    shown = "–" if worst is None else f"{worst:.3f}"
    return (
        f"- {r['arm']} {r['teacher']} seed {r['seed']} {r['geometry']['shape']}: "
        f"converged {r['converged']}, solved {r['solved']}, training episodes "
        f"{r['metrics']['train_episodes']}, eval {sum(e['success'] for e in ev)}/{len(ev)}, "
        f"worst distance {shown} of the extent"
    )


def main(argv: list[str]) -> int:
    folders = argv[1:]
    if not folders:
        print(__doc__)
        return 2
    runs = load_runs(folders)
    if not runs:
        print(f"lasa_v2_runs: no lasa-arm-v2 run documents in {', '.join(folders)}")
        return 2
    print("\n".join(line(r) for r in runs))
    solved = sum(r["solved"] for r in runs)
    passed = sum(r["evaluation_success_rate"] >= 0.8 for r in runs)
    print(f"\n{len(runs)} runs: {solved} solved, {passed} with evaluation >= 80 %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
