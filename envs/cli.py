"""The ``lmds-bench`` command line.

Subcommands:
    lasa    the LASA handwriting benchmark (protocol lasa-rollouts-v4), no robot
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any


def _parse_value(text: str) -> Any:
    import json

    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _parse_sets(items: Sequence[str]) -> dict[str, Any]:
    from envs.exceptions import ConfigError

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = _parse_value(value.strip())
    return out


def _eprint(*args: Any) -> None:
    print(*args, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------- lasa
def _add_lasa(sub: argparse._SubParsersAction) -> None:
    from lmds.lasa_benchmark import LasaSettings

    d = LasaSettings()
    p = sub.add_parser(
        "lasa",
        help="LASA handwriting benchmark (lasa-rollouts-v4): GP-MDS vs the linear DS",
        description=(
            "For each LASA shape, learn GP-MDS on the linear DS f(x) = -gain x from demos 0-4 "
            "(normalised units), roll out from the protocol's 48 starts (12 ID, 36 OOD), and "
            "report success rates, mean reference distance, DTW, held-out velocity MSE, points "
            "kept, learning and query time; the same for the unmodulated linear DS."
        ),
    )
    p.add_argument(
        "--shapes",
        default="all",
        help="comma-separated LASA shape names, or 'all' (default: all 30)",
    )
    p.add_argument("--json", metavar="PATH", help="write the results as JSON (atomically)")
    p.add_argument("--plots", metavar="DIR", help="write one PNG per shape into DIR")
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help=(
            "override a GP-MDS setting (repeatable). Keys and defaults: "
            + ", ".join(f"{k}={v}" for k, v in vars(d).items())
        ),
    )
    p.add_argument(
        "--workers", type=int, default=2, help="worker processes (default: 2, the machine's cores)"
    )
    p.add_argument("--rerun", metavar="PATH.rrd", help="write a rerun recording of the run")
    p.set_defaults(func=_cmd_lasa)


def _cmd_lasa(args: argparse.Namespace) -> int:
    from envs.results import versions, write_json_atomic
    from lmds import lasa
    from lmds.lasa_benchmark import (
        TABLE_HEADER,
        LasaSettings,
        format_row,
        run_benchmark,
        summarise,
    )

    names = list(lasa.NAMES) if args.shapes == "all" else [s for s in args.shapes.split(",") if s]
    for n in names:
        if n not in lasa.NAMES:
            raise SystemExit(
                f"lmds-bench lasa: unknown shape {n!r}; valid: {', '.join(lasa.NAMES)}"
            )
    settings = LasaSettings().replace(**_parse_sets(args.set))
    if args.workers < 1:
        raise SystemExit("lmds-bench lasa: --workers must be >= 1")
    _eprint(f"LASA benchmark (lasa-rollouts-v4): {len(names)} shape(s), {args.workers} worker(s)")
    _eprint(f"settings: {vars(settings)}")
    print(TABLE_HEADER, flush=True)
    t0 = time.perf_counter()

    def progress(done: int, total: int, res: list[dict[str, Any]]) -> None:
        for r in res:
            print(format_row(r), flush=True)
        _eprint(f"  [{done}/{total}] {res[0]['shape']} done, {time.perf_counter() - t0:.1f} s")

    results = run_benchmark(
        names, settings, workers=args.workers, plots_dir=args.plots, progress=progress
    )
    wall = time.perf_counter() - t0
    summary = summarise(results)
    print()
    print("overall (mean over shapes; MSE median):")
    for method, s in summary.items():
        print(
            f"  {method:<6} success ID {s['success_rate_id']:.1%} OOD {s['success_rate_ood']:.1%} "
            f"all {s['success_rate_all']:.1%} | MRD ID {s['mean_reference_distance_id']:.4f} "
            f"OOD {s['mean_reference_distance_ood']:.4f} | DTW {s['dtw']:.4f} | "
            f"MSE {s['velocity_mse_heldout_median']:.4f} | kept {s['points_kept_mean']:.0f} | "
            f"learn {s['learn_s_mean'] * 1e3:.0f} ms (max {s['learn_s_max'] * 1e3:.0f}) | "
            f"query {s['query_us_mean']:.1f} us"
        )
    print(f"wall time {wall:.1f} s")
    if args.json:
        doc = {
            "protocol": lasa.PROTOCOL,
            "settings": vars(settings),
            "results": results,
            "summary": summary,
            "wall_s": wall,
            "versions": versions(),
        }
        write_json_atomic(args.json, doc)
        _eprint(f"wrote {args.json}")
    if args.rerun:
        from envs.rerun_log import log_lasa

        log_lasa(args.rerun, names, settings)
        _eprint(f"wrote {args.rerun}")
    return 0


# ---------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lmds-bench``."""
    parser = argparse.ArgumentParser(
        prog="lmds-bench",
        description=(
            "Incremental motion learning with Locally Modulated Dynamical Systems (GP-MDS): "
            "the LASA benchmark and MuJoCo tasks on 7-DoF arms."
        ),
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_lasa(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lmds-bench`` console script."""
    from envs.exceptions import EnvsError
    from lmds.exceptions import LMDSError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (EnvsError, LMDSError) as exc:
        parser.exit(2, f"lmds-bench {args.command}: error: {exc}\n")
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
