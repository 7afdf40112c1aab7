"""Print the README's arm-task learner table from a sweep store (one JSON per run).

    lmds-bench suite --teachers perfect --seeds 0-4 \\
        --learners gpmds,gpmds-dense,additive-gp,gmr,none --out results/arm-learners
    .venv/bin/python scripts/arm_learners_table.py results/arm-learners [MORE...] [--seeds 0-4]

One row per task, arm and learner over the runs found (``run_status == "ok"``; others
counted as failed): runs, loop converged (runs whose loop reached a converged episode),
solved (converged with the held-out evaluation mostly successful; "–" for runs made
before results recorded it), evaluation success (mean), episodes to success (median over the
converged runs), teacher time (correction time, mean [s]), points kept (mean) and
learning time per run (``timings.learning_s``, mean [ms]); the figures come from
:func:`envs.outputs.report_learners.figures`, as in the report.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from envs.outputs.report_learners import figures, learner_of
from envs.sweep.spec import parse_seeds


def table(records: list[dict[str, Any]], order: list[str] | None = None) -> str:
    """The markdown table of the records (see the module docstring)."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    failed: dict[tuple[str, str, str], int] = defaultdict(int)
    for r in records:
        key = (str(r["task"]), str(r["arm"]), learner_of(r))
        if r.get("run_status", "ok") == "ok":
            groups[key].append(r)
        else:
            failed[key] += 1
    rank = {n: i for i, n in enumerate(order or [])}
    keys = sorted(set(groups) | set(failed), key=lambda k: (k[0], k[1], rank.get(k[2], 99), k[2]))
    lines = [
        "| task | arm | learner | runs | loop converged | solved | eval. success | episodes to "
        "success (median) | teacher time [s] | points kept | learning time per run [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k in keys:
        f = figures(groups.get(k, []))
        n_fail = failed.get(k, 0)
        runs = f"{f['runs']}" + (f" (+{n_fail} failed)" if n_fail else "")

        def fmt(v: Any, spec: str) -> str:
            return "–" if v is None else format(v, spec)

        lines.append(
            f"| {k[0]} | {k[1]} | {k[2]} | {runs} | {fmt(f['loop converged'], '.0%')} "
            f"| {fmt(f['solved'], '.0%')} "
            f"| {fmt(f['eval. success'], '.0%')} | {fmt(f['episodes to success'], '.1f')} "
            f"| {fmt(f['teacher time'], '.1f')} | {fmt(f['points kept'], '.0f')} "
            f"| {fmt(None if f['learning time'] is None else 1e3 * f['learning time'], '.0f')} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store", nargs="+", help="the sweeps' --out folders")
    parser.add_argument("--seeds", default="", help="only these seeds, e.g. 0-4 (default all)")
    parser.add_argument(
        "--order",
        default="gpmds,gpmds-dense,additive-gp,gmr,none",
        help="learner order in the table",
    )
    parser.add_argument("--teacher", default="perfect", help="only runs of this teacher")
    args = parser.parse_args(argv)
    seeds = set(parse_seeds(args.seeds)) if args.seeds else None
    records = []
    for path in sorted(p for store in args.store for p in Path(store).glob("*.json")):
        try:
            doc = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if not (isinstance(doc, dict) and "task" in doc and doc.get("teacher") == args.teacher):
            continue
        if seeds is None or doc.get("seed") in seeds:
            records.append(doc)
    if not records:
        print(f"no runs of teacher {args.teacher!r} in {', '.join(args.store)}", file=sys.stderr)
        return 1
    print(table(records, args.order.split(",")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
