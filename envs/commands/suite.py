"""``lmds-bench suite``: every task x arm x teacher over several seeds, in a process pool."""

from __future__ import annotations

import argparse
import time
from typing import Any

from envs.commands.common import (
    TASK_EPILOG,
    check_job,
    collect_overrides,
    eprint,
    make_hook,
    summary_line,
    write_outputs,
)

__all__ = ["add_suite", "cmd_suite", "summarise_suite"]


def add_suite(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "suite",
        help="every task x arm x teacher over several seeds, in parallel, with a summary",
        description=(
            "Run every task on every arm with each teacher profile over several seeds, in a "
            "process pool, print one line per run as it finishes and a summary table "
            "(success rate, episodes to success, evaluation success rate, correction time, "
            "real-time factors). --out DIR writes one JSON per run, --json one document "
            "with every result and the summary."
        ),
        epilog=TASK_EPILOG + " Overrides apply to every task that has the key.",
    )
    p.add_argument("--tasks", default="all", help="comma-separated task names or 'all'")
    p.add_argument("--arms", default="wam,kuka", help="comma-separated arms (default wam,kuka)")
    p.add_argument(
        "--teachers", default="perfect,none", help="comma-separated profiles (default perfect,none)"
    )
    p.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 per combination (default 3)")
    p.add_argument("--episodes", type=int, help="most training episodes per run")
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override one config value (repeatable; see below)",
    )
    p.add_argument("--config", metavar="FILE.json", help="overrides from a JSON file")
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--json", metavar="PATH", help="write all results and the summary as JSON")
    p.add_argument("--out", metavar="DIR", help="write one JSON per run into DIR")
    p.add_argument("--rerun", metavar="PATH.rrd", help="rerun recording (forces --workers 1)")
    p.set_defaults(func=cmd_suite)


def _suite_job(job: tuple[str, str, str, int, dict[str, Any]]) -> dict[str, Any]:
    from envs.teaching.loop import run_task

    task, arm, teacher, seed, overrides = job
    return run_task(task, arm, seed, teacher, overrides)


def summarise_suite(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, arm, teacher): rates and means over the seeds."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["task"], r["arm"], r["teacher"]), []).append(r)
    rows = []
    for (task, arm, teacher), rs in sorted(groups.items()):
        ets = [r["episodes_to_success"] for r in rs if r["episodes_to_success"] is not None]
        rows.append(
            {
                "task": task,
                "arm": arm,
                "teacher": teacher,
                "runs": len(rs),
                "success_rate": sum(r["success"] for r in rs) / len(rs),
                "episodes_to_success_mean": sum(ets) / len(ets) if ets else None,
                "evaluation_success_rate": sum(r["evaluation_success_rate"] for r in rs) / len(rs),
                "correction_time_s_mean": sum(r["correction_time_s"] for r in rs) / len(rs),
                "points_kept_mean": sum(r["points_kept"] for r in rs) / len(rs),
                "real_time_factor_train": _mean_rtf(rs, "train"),
                "real_time_factor_eval": _mean_rtf(rs, "eval"),
                "wall_s": sum(r["timings"]["total_s"] for r in rs),
            }
        )
    return rows


def _mean_rtf(rs: list[dict[str, Any]], phase: str) -> float:
    sim = sum(r["timings"][f"{phase}_sim_s"] for r in rs)
    wall = sum(r["timings"][f"{phase}_wall_s"] for r in rs)
    return sim / wall if wall > 0 else 0.0


def _print_table(rows: list[dict[str, Any]]) -> None:
    head = (
        f"{'task':<18} {'arm':<5} {'teacher':<8} {'runs':>4} {'success':>8} {'episodes':>8} "
        f"{'eval':>6} {'corr s':>7} {'points':>7} {'RTF tr':>7} {'RTF ev':>7}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        ets = r["episodes_to_success_mean"]
        print(
            f"{r['task']:<18} {r['arm']:<5} {r['teacher']:<8} {r['runs']:>4} "
            f"{r['success_rate']:>8.0%} {'-' if ets is None else f'{ets:.1f}':>8} "
            f"{r['evaluation_success_rate']:>6.0%} {r['correction_time_s_mean']:>7.1f} "
            f"{r['points_kept_mean']:>7.0f} {r['real_time_factor_train']:>6.1f}x "
            f"{r['real_time_factor_eval']:>6.1f}x"
        )


def cmd_suite(args: argparse.Namespace) -> int:
    import concurrent.futures as cf
    import multiprocessing as mp
    from pathlib import Path

    from envs.exceptions import ConfigError
    from envs.outputs.results import versions, write_json_atomic
    from envs.tasks.registry import all_names, get

    tasks = list(all_names()) if args.tasks == "all" else [t for t in args.tasks.split(",") if t]
    arms = [a for a in args.arms.split(",") if a]
    teachers = [t for t in args.teachers.split(",") if t]
    if args.seeds < 1:
        raise ConfigError("--seeds must be >= 1")
    if args.workers < 1:
        raise ConfigError("--workers must be >= 1")
    overrides = collect_overrides(args)
    if args.episodes is not None:
        overrides["max_episodes"] = args.episodes
    fields = {t: set(get(t).config_class.__dataclass_fields__) for t in tasks}
    unknown = sorted(set(overrides) - set().union(*fields.values()))
    if unknown:
        raise ConfigError(
            f"unknown config key(s) {', '.join(unknown)} for every task; "
            "`lmds-bench list --keys` prints the valid ones"
        )
    jobs = []
    for task in tasks:
        mine = {k: v for k, v in overrides.items() if k in fields[task]}
        for arm in arms:
            for teacher in teachers:
                check_job(task, arm, teacher, mine)
                jobs.extend((task, arm, teacher, s, mine) for s in range(args.seeds))
    hook = make_hook(args.rerun)
    workers = 1 if hook is not None else min(args.workers, len(jobs))
    eprint(f"suite: {len(jobs)} run(s) ({len(tasks)} task(s) x {len(arms)} arm(s) x "
            f"{len(teachers)} teacher(s) x {args.seeds} seed(s)), {workers} worker(s)")  # fmt: skip
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []

    def done(r: dict[str, Any]) -> None:
        results.append(r)
        eprint(f"  [{len(results)}/{len(jobs)}] {time.perf_counter() - t0:6.1f} s  " +
                summary_line(r))  # fmt: skip

    if workers == 1:
        from envs.teaching.loop import run_task

        for task, arm, teacher, seed, ov in jobs:
            done(run_task(task, arm, seed, teacher, ov, hook=hook))
    else:
        ctx = mp.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            for fut in cf.as_completed([pool.submit(_suite_job, j) for j in jobs]):
                done(fut.result())
    wall = time.perf_counter() - t0
    results.sort(key=lambda r: (r["task"], r["arm"], r["teacher"], r["seed"]))
    rows = summarise_suite(results)
    print()
    _print_table(rows)
    print(f"wall time {wall:.1f} s for {len(jobs)} run(s) on {workers} worker(s)")
    if args.out:
        out = Path(args.out)
        for r in results:
            write_json_atomic(
                out / f"{r['task']}_{r['arm']}_{r['teacher']}_seed{r['seed']}.json", r
            )
        eprint(f"wrote {len(results)} file(s) into {out}")
    doc = {"summary": rows, "results": results, "wall_s": wall, "workers": workers,
           "versions": versions()}  # fmt: skip
    write_outputs(args.json, doc)
    return 0
