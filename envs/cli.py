"""The ``lmds-bench`` command line.

Subcommands:
    lasa    the LASA handwriting benchmark (protocol lasa-rollouts-v4), no robot
    list    the MuJoCo tasks, their arms and the teacher profiles
    run     one task on one arm: teacher-corrected episodes, then the held-out evaluation
    suite   every task x arm x teacher over several seeds, in parallel, with a summary
    report  a markdown page with PNG plots from the JSON results in a folder

Bad input (unknown task, arm or teacher, malformed overrides, unreachable geometry) is
reported before anything runs, with exit status 2, and leaves no result files.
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
    from envs.outputs.results import versions, write_json_atomic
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
        from envs.outputs.rerun import log_lasa

        log_lasa(args.rerun, names, settings)
        _eprint(f"wrote {args.rerun}")
    return 0


# ---------------------------------------------------------------------------- tasks
_TASK_EPILOG = (
    "Overrides: --set KEY=VALUE (repeatable; VALUE is JSON: 0.02, true, [0.5, 0.1, 0.3], "
    "or a bare string) and --config FILE.json (an object of key: value pairs; --set wins). "
    "Keys are the task config's fields: `lmds-bench list --keys` prints them with defaults."
)


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    from envs.tasks.config import load_overrides

    out: dict[str, Any] = {}
    if getattr(args, "config", None):
        out.update(load_overrides(args.config))
    out.update(_parse_sets(args.set))
    return out


def _add_list(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "list",
        help="list the MuJoCo tasks, their arms and the teacher profiles",
        description="List the registered tasks (versioned names), the arms each runs on "
        "(default first) and the teacher profiles.",
    )
    p.add_argument("--keys", action="store_true", help="also print each task's config keys")
    p.set_defaults(func=_cmd_list)


def _cmd_list(args: argparse.Namespace) -> int:
    from envs.tasks.config import config_to_dict
    from envs.tasks.registry import all_names, get
    from envs.teaching.teacher import PROFILES

    for name in all_names():
        cls = get(name)
        arms = [cls.default_arm] + [a for a in cls.arms if a != cls.default_arm]
        doc = (cls.__module__ and __import__(cls.__module__, fromlist=["x"]).__doc__) or ""
        summary = doc.strip().splitlines()[0].split(": ", 1)[-1] if doc.strip() else ""
        summary = summary[:1].upper() + summary[1:]
        print(f"{name:<20} arms: {', '.join(arms):<10} {summary}")
        if args.keys:
            for key, value in config_to_dict(cls.config_class()).items():
                print(f"    {key} = {value}")
    print(f"teachers: {', '.join(PROFILES)}")
    return 0


def _add_run(sub: argparse._SubParsersAction) -> None:
    from envs.teaching.teacher import PROFILES

    p = sub.add_parser(
        "run",
        help="run one task: teacher-corrected episodes, then the held-out evaluation",
        description=(
            "Run the incremental loop on one task: training episodes in which the scripted "
            "teacher corrects the policy and GP-MDS learns the corrections, until an episode "
            "succeeds without intervention (or --episodes), then an evaluation without the "
            "teacher from the task's held-out starts. Prints progress and a summary; "
            "--json writes the full result."
        ),
        epilog=_TASK_EPILOG,
    )
    p.add_argument("task", help="task name (see `lmds-bench list`)")
    p.add_argument("--arm", help="wam or kuka (default: the task's default arm)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run's generator (default 0)")
    p.add_argument(
        "--episodes", type=int, help="most training episodes (default: the config's max_episodes)"
    )
    p.add_argument(
        "--teacher",
        default="perfect",
        help=f"teacher profile: {', '.join(PROFILES)} (default perfect; none = the baseline)",
    )
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override one config value (repeatable; see below)",
    )
    p.add_argument("--config", metavar="FILE.json", help="overrides from a JSON file")
    p.add_argument("--json", metavar="PATH", help="write the result as JSON (atomically)")
    p.add_argument("--rerun", metavar="PATH.rrd", help="write a rerun recording of the run")
    p.set_defaults(func=_cmd_run)


def _check_job(task: str, arm: str | None, teacher: str, overrides: dict[str, Any]) -> Any:
    """Validate a run's inputs without simulating (raises EnvsError)."""
    from envs.exceptions import UnknownNameError
    from envs.tasks.registry import make_task
    from envs.teaching.teacher import PROFILES

    if teacher not in PROFILES:
        raise UnknownNameError(
            f"unknown teacher profile {teacher!r}; available: {', '.join(PROFILES)}"
        )
    return make_task(task, arm, overrides)


def _make_hook(path: str | None) -> Any:
    if not path:
        return None
    try:
        from envs.outputs.rerun import RerunHook
    except ImportError as exc:  # the logger is optional
        from envs.exceptions import ConfigError

        raise ConfigError(f"--rerun needs envs.outputs.rerun.RerunHook: {exc}") from exc
    return RerunHook(path)


def _summary_line(r: dict[str, Any]) -> str:
    ets = r["episodes_to_success"]
    t = r["timings"]
    return (
        f"{r['task']:<18} {r['arm']:<5} {r['teacher']:<8} seed {r['seed']:<3} "
        f"success {'yes' if r['success'] else 'no ':<3} "
        f"episodes {'-' if ets is None else ets!s:<2} "
        f"eval {r['evaluation_success_rate']:.0%} "
        f"corr {r['correction_time_s']:.1f} s points {r['points_kept']} "
        f"RTF train {t['real_time_factor_train']:.1f}x eval {t['real_time_factor_eval']:.1f}x "
        f"({t['total_s']:.1f} s)"
    )


def _cmd_run(args: argparse.Namespace) -> int:
    from envs.outputs.results import write_json_atomic
    from envs.teaching.loop import run_task

    overrides = _overrides(args)
    if args.episodes is not None:
        overrides["max_episodes"] = args.episodes
    task = _check_job(args.task, args.arm, args.teacher, overrides)
    hook = _make_hook(args.rerun)
    _eprint(
        f"{task.name} on {task.arm}, teacher {args.teacher}, seed {args.seed}, "
        f"up to {task.config.max_episodes} training episode(s)"
    )
    result = run_task(
        task.name,
        task.arm,
        args.seed,
        args.teacher,
        task.config,
        hook=hook,
        progress=_eprint,
    )
    print(_summary_line(result))
    for key, value in result["metrics"].items():
        print(f"  {key}: {value:.4g}" if isinstance(value, float) else f"  {key}: {value}")
    if args.json:
        write_json_atomic(args.json, result)
        _eprint(f"wrote {args.json}")
    if args.rerun:
        _eprint(f"wrote {args.rerun}")
    return 0


def _add_suite(sub: argparse._SubParsersAction) -> None:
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
        epilog=_TASK_EPILOG + " Overrides apply to every task that has the key.",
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
    p.set_defaults(func=_cmd_suite)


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


def _cmd_suite(args: argparse.Namespace) -> int:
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
    overrides = _overrides(args)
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
                _check_job(task, arm, teacher, mine)
                jobs.extend((task, arm, teacher, s, mine) for s in range(args.seeds))
    hook = _make_hook(args.rerun)
    workers = 1 if hook is not None else min(args.workers, len(jobs))
    _eprint(f"suite: {len(jobs)} run(s) ({len(tasks)} task(s) x {len(arms)} arm(s) x "
            f"{len(teachers)} teacher(s) x {args.seeds} seed(s)), {workers} worker(s)")  # fmt: skip
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []

    def done(r: dict[str, Any]) -> None:
        results.append(r)
        _eprint(f"  [{len(results)}/{len(jobs)}] {time.perf_counter() - t0:6.1f} s  " +
                _summary_line(r))  # fmt: skip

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
        _eprint(f"wrote {len(results)} file(s) into {out}")
    if args.json:
        doc = {"summary": rows, "results": results, "wall_s": wall, "workers": workers,
               "versions": versions()}  # fmt: skip
        write_json_atomic(args.json, doc)
        _eprint(f"wrote {args.json}")
    return 0


# ---------------------------------------------------------------------------- report
def _add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="a markdown report with PNG plots from JSON results",
        description=(
            "Read every *.json result under RESULTS_DIR (from `lasa --json`, `run --json`, "
            "`suite --json`/`--out`) and write report.md with PNG plots: success per task and "
            "arm, episodes to success, learning curves (tracking error, points kept), and the "
            "LASA table. Files that are not results are listed as skipped."
        ),
    )
    p.add_argument("results_dir", metavar="RESULTS_DIR", help="folder with JSON results")
    p.add_argument("--out", metavar="DIR", help="output folder (default: RESULTS_DIR/report)")
    p.set_defaults(func=_cmd_report)


def _cmd_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from envs.exceptions import ConfigError

    if not Path(args.results_dir).is_dir():
        raise ConfigError(f"RESULTS_DIR {args.results_dir!r} is not a folder")
    from envs.outputs.report import make_report

    path = make_report(args.results_dir, args.out)
    print(f"wrote {path}")
    return 0


# ---------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lmds-bench``."""
    parser = argparse.ArgumentParser(
        prog="lmds-bench",
        description=(
            "Incremental motion learning with Locally Modulated Dynamical Systems (GP-MDS): "
            "the LASA benchmark and MuJoCo tasks on 7-DoF arms (list, run, suite, report)."
        ),
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_lasa(sub)
    _add_list(sub)
    _add_run(sub)
    _add_suite(sub)
    _add_report(sub)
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
