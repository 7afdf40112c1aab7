"""Compare two result folders (or two result files) apart from the timing fields.

    python benchmarks/compare_results.py A B [--ignore KEY ...]

A and B are folders of result JSON (``lmds-bench suite --out DIR``, ``run --json``,
``lasa --json``; every ``*.json`` below them, matched by relative path) or two JSON
files (``suite --json FILE``). Values must be equal exactly (floats as written), except
the wall-clock fields, which differ from run to run on any machine:

    timings.{total_s, setup_s, transit_s, learning_s, train_wall_s, eval_wall_s,
             real_time_factor_train, real_time_factor_eval}   (a run's timings block)
    summary[].{wall_s, real_time_factor_train, real_time_factor_eval}   (suite rows)
    wall_s                                                   (a suite or LASA document)

The simulated times (``timings.train_sim_s``, ``eval_sim_s``, episodes' ``duration_s``)
are compared: they are determined by the seed. ``--ignore KEY`` drops a further key
wherever it occurs (e.g. ``versions`` to compare runs made with other versions).
Exit 0 when equal, 1 with the differing paths otherwise, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

TIMING_KEYS = frozenset(
    {
        "total_s",
        "setup_s",
        "transit_s",
        "learning_s",
        "train_wall_s",
        "eval_wall_s",
        "real_time_factor_train",
        "real_time_factor_eval",
        "wall_s",
    }
)


def diff(a: Any, b: Any, ignore: frozenset[str], path: str = "") -> list[str]:
    """Paths where ``a`` and ``b`` differ, skipping keys in ``ignore`` at any depth."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k in ignore:
                continue
            p = f"{path}.{k}" if path else k
            if k not in a or k not in b:
                out.append(f"{p}: only in {'B' if k not in a else 'A'}")
            else:
                out.extend(diff(a[k], b[k], ignore, p))
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} vs {len(b)} items"]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in diff(x, y, ignore, f"{path}[{i}]")
        ]
    if type(a) is not type(b) or a != b:
        return [f"{path}: {a!r:.80} vs {b!r:.80}"]
    return []


def _load(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise SystemExit(f"compare_results: cannot read {path}: {e}") from e


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("a", type=Path)
    p.add_argument("b", type=Path)
    p.add_argument("--ignore", action="append", default=[], metavar="KEY")
    args = p.parse_args(argv)
    ignore = TIMING_KEYS | set(args.ignore)
    if args.a.is_dir() and args.b.is_dir():
        fa = {f.relative_to(args.a) for f in args.a.rglob("*.json")}
        fb = {f.relative_to(args.b) for f in args.b.rglob("*.json")}
        pairs = [(args.a / f, args.b / f, str(f)) for f in sorted(fa & fb)]
        missing = [f"{f}: only in {'A' if f in fa else 'B'}" for f in sorted(fa ^ fb)]
    elif args.a.is_file() and args.b.is_file():
        pairs, missing = [(args.a, args.b, args.a.name)], []
    else:
        print("compare_results: give two folders or two files", file=sys.stderr)
        return 2
    if not pairs:
        print("compare_results: no JSON files in common", file=sys.stderr)
        return 2
    bad = list(missing)
    for fa_, fb_, name in pairs:
        bad.extend(f"{name}: {d}" for d in diff(_load(fa_), _load(fb_), frozenset(ignore)))
    if bad:
        print(f"compare_results: {len(bad)} difference(s) between {args.a} and {args.b}:")
        print("\n".join(f"  {d}" for d in bad[:200]))
        return 1
    print(f"compare_results: {len(pairs)} file(s) identical apart from {', '.join(sorted(ignore))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
