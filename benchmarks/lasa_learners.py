"""Run the LASA benchmark (lasa-rollouts-v4) for every learner and print a markdown table.

    .venv/bin/python benchmarks/lasa_learners.py               # all 30 shapes, every learner
    .venv/bin/python benchmarks/lasa_learners.py --shapes CShape,Leaf_1 --learners gpmds,gmr
    .venv/bin/python benchmarks/lasa_learners.py --workers 1 --json DIR/lasa_learners.json

All learners run in one process tree, one after the other, with the same worker
count, so their learning and query times are measured side by side. The results go to
``--json`` (default ``results/lasa-learners/lasa_learners.json``, rewritten atomically
after each learner, so an interrupted run keeps what it measured) as a LASA document
the report and ``lmds-bench table --kind lasa`` read (``results``: one row per shape
and learner). The table printed at the end is ``lmds-bench table`` of that file with the
:data:`TABLE` metrics: per learner, means over shapes unless stated, success ID / OOD (fraction
of the protocol's rollouts reaching the target), MRD ID / OOD (mean reference
distance, normalised units), held-out velocity MSE (median over shapes), reach
(fraction of the stability rollouts, the 48 protocol starts plus an 8 x 8 grid over
the shape's box, reaching x*), spurious points found in all shapes (|g| < 1e-3 away
from x*), those with a stable Jacobian, the number of shapes with any, points kept,
learning time per shape (all five demonstrations) and query time (one single-point
velocity call).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from envs.commands.table import main as table_main
from lmds import lasa
from lmds._io import atomic_write_bytes
from lmds.lasa_benchmark import run_benchmark, summarise
from lmds.learners import names as learner_names

#: The metrics of the printed table (``lmds-bench table --kind lasa``).
TABLE = (
    "success_id,success_ood,mrd_id,mrd_ood,mse_heldout,reach,spurious,spurious_stable,"
    "spurious_shapes,points,learn_ms,query_us"
)


def _write(
    path: Path,
    shapes: list[str],
    workers: int,
    walls: dict[str, float],
    results: list[dict[str, Any]],
) -> None:
    doc = {
        "protocol": lasa.PROTOCOL,
        "shapes": shapes,
        "workers": workers,
        "wall_s": walls,
        "summary": summarise(results),
        "results": results,
    }
    atomic_write_bytes(path, json.dumps(doc, indent=1).encode())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", default="all", help="comma-separated shape names or 'all'")
    p.add_argument("--learners", default="all", help="comma-separated learner names or 'all'")
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument(
        "--json",
        metavar="PATH",
        default="results/lasa-learners/lasa_learners.json",
        help="the results as JSON, written atomically after each learner",
    )
    args = p.parse_args(argv)
    shapes = list(lasa.NAMES) if args.shapes == "all" else args.shapes.split(",")
    learners = learner_names() if args.learners == "all" else args.learners.split(",")
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    results: list[dict[str, Any]] = []
    walls: dict[str, float] = {}
    t_all = time.perf_counter()
    for name in learners:
        t0 = time.perf_counter()
        res = run_benchmark(shapes, learner=name, workers=args.workers)
        walls[name] = time.perf_counter() - t0
        results += [r for r in res if r["method"] == name]
        print(f"{name}: {len(shapes)} shapes in {walls[name]:.0f} s", file=sys.stderr, flush=True)
        _write(out, shapes, args.workers, walls, results)
    print(
        f"\n{len(shapes)} LASA shape(s), lasa-rollouts-v4, {args.workers} worker(s); "
        f"total wall time {time.perf_counter() - t_all:.0f} s\n",
        flush=True,
    )
    where = f"file={out.parent / out.name}"  # the name the table gives the file
    argv = [str(out.parent), "--kind", "lasa", "--where", where, "--metric", TABLE]
    return table_main([*argv, "--format", "markdown"])


if __name__ == "__main__":
    raise SystemExit(main())
