"""Run the LASA benchmark (lasa-rollouts-v4) for every learner and print a markdown table.

    .venv/bin/python scripts/lasa_learners.py                 # all 30 shapes, every learner
    .venv/bin/python scripts/lasa_learners.py --shapes CShape,Leaf_1 --learners gpmds,gmr
    .venv/bin/python scripts/lasa_learners.py --json lasa_learners.json

All learners run in one process tree, one after the other, with the same worker
count, so their learning and query times are measured side by side. Columns (means
over shapes unless stated): success ID / OOD (fraction of the protocol's rollouts
reaching the target), MRD ID / OOD (mean reference distance, normalised units),
held-out velocity MSE (median over shapes), reach (fraction of the stability
rollouts, the 48 protocol starts plus an 8 x 8 grid over the shape's box, reaching
x*), spurious points found in all shapes (|g| < 1e-3 away from x*; in brackets
those with a stable Jacobian) and the number of shapes with any, points kept,
learning time per shape (all five demonstrations) and query time (one
single-point velocity call).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from lmds import lasa
from lmds._io import atomic_write_bytes
from lmds.lasa_benchmark import run_benchmark, summarise
from lmds.learners import names as learner_names


def _table(summaries: dict[str, dict[str, float]]) -> str:
    head = (
        "| learner | success ID | success OOD | MRD ID | MRD OOD | MSE held-out (median) "
        "| reach (grid + 48) | spurious found [stable] (shapes) | points kept "
        "| learn [ms/shape] | query [us] |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for name, s in summaries.items():
        lines.append(
            f"| {name} | {s['success_rate_id']:.1%} | {s['success_rate_ood']:.1%} "
            f"| {s['mean_reference_distance_id']:.4f} | {s['mean_reference_distance_ood']:.4f} "
            f"| {s['velocity_mse_heldout_median']:.4f} | {s['reach_fraction_mean']:.1%} "
            f"| {s.get('spurious_total', 0)} [{s.get('spurious_stable_total', 0)}] "
            f"({s.get('shapes_with_spurious', 0)}) | {s['points_kept_mean']:.0f} "
            f"| {s['learn_s_mean'] * 1e3:.0f} | {s['query_us_mean']:.1f} |"
        )
    return "\n".join(lines)


def _write(path, shapes, workers, walls, summaries, results) -> None:
    doc = {
        "protocol": lasa.PROTOCOL,
        "shapes": shapes,
        "workers": workers,
        "wall_s": walls,
        "summary": summaries,
        "results": results,
    }
    atomic_write_bytes(path, json.dumps(doc, indent=1).encode())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", default="all", help="comma-separated shape names or 'all'")
    p.add_argument("--learners", default="all", help="comma-separated learner names or 'all'")
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--json", metavar="PATH", help="write all results as JSON (atomically)")
    args = p.parse_args(argv)
    shapes = list(lasa.NAMES) if args.shapes == "all" else args.shapes.split(",")
    learners = learner_names() if args.learners == "all" else args.learners.split(",")
    all_results: dict[str, list[dict]] = {}
    summaries: dict[str, dict[str, float]] = {}
    walls: dict[str, float] = {}
    t_all = time.perf_counter()
    for name in learners:
        t0 = time.perf_counter()
        res = run_benchmark(shapes, learner=name, workers=args.workers)
        walls[name] = time.perf_counter() - t0
        rows = [r for r in res if r["method"] == name]
        all_results[name] = rows
        summaries[name] = summarise(rows)[name]
        print(f"{name}: {len(shapes)} shapes in {walls[name]:.0f} s", file=sys.stderr, flush=True)
        print(_table({name: summaries[name]}).splitlines()[-1], file=sys.stderr, flush=True)
        if args.json:  # after each learner, so an interrupted run keeps what it measured
            _write(args.json, shapes, args.workers, walls, summaries, all_results)
    print(
        f"\n{len(shapes)} LASA shape(s), lasa-rollouts-v4, {args.workers} worker(s); "
        f"total wall time {time.perf_counter() - t_all:.0f} s\n"
    )
    print(_table(summaries))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
