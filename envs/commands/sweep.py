"""``lmds-bench sweep SPEC``, and the part every sweep command shares (``suite`` too)."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import signal
from typing import Any

from envs.commands.common import (
    add_learner_options,
    add_perturb_options,
    eprint,
    learners_of,
    parse_sets,
    perturb_spec_fields,
)
from envs.sweep.claims import DEFAULT_STALE_S, MIN_STALE_S

__all__ = ["RUN_OPTIONS_EPILOG", "add_run_options", "add_sweep", "cmd_sweep", "execute_spec"]

RUN_OPTIONS_EPILOG = (
    "Store: one JSON per run in --out, named <task>_<arm>_<teacher>_seed<N>-<key8>.json, "
    "written as each run finishes; the key hashes task, arm, teacher, learner, seed, the "
    "resolved config and the version. Running the same command again computes only what "
    "is missing (--redo: everything, --retry-failed: the failed runs too). The summary and "
    "--json are read from the store. Several drivers (another terminal, or machines "
    "sharing the disk) may run on one --out at once: each claims a run in a "
    "<record>.claim file before computing it, so each run is computed once; a driver "
    "finishes when every run is recorded, waiting for the runs other drivers hold, and "
    "takes over a claim not refreshed for --stale-claim seconds. Ctrl-C or SIGTERM stops "
    "within seconds, keeps every finished run and prints the command that resumes. Exit "
    "status: 0 success, 1 a run failed (error or timeout, recorded in the store) or the "
    "store could not be written mid-sweep (full disk, read-only: one line naming the file "
    "and the command that resumes), 2 bad usage, config or input (one line, nothing "
    "run), 130 interrupted."
)


def add_run_options(p: argparse.ArgumentParser, default_out: str | None) -> None:
    """The options of every sweep command: store, backend, timeout, outputs."""
    from envs.sweep.backends import RAY_CONNECT_TIMEOUT_S

    p.add_argument(
        "--seeds",
        help="seeds: integers and inclusive ranges, e.g. 0-9,100,200-205",
    )
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override one config value in every run that has the key (repeatable)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default=default_out,
        help="the result store, one JSON per run"
        + (f" (default {default_out})" if default_out else ""),
    )
    p.add_argument("--json", metavar="PATH", help="write the summary and every record as JSON")
    p.add_argument("--backend", default="local", help="local (a process pool, default) or ray")
    p.add_argument(
        "--workers", type=int, default=2, help="local processes / local Ray CPUs (default 2)"
    )
    p.add_argument(
        "--address",
        help="with --backend ray: 'auto', host:port or ray://host:port of a running "
        f"cluster, probed first (nothing answering: an error within {RAY_CONNECT_TIMEOUT_S:g} "
        "s per address; "
        "default: start a local Ray instance)",
    )
    p.add_argument("--run-timeout", type=float, metavar="S", help="end a run after S seconds")
    p.add_argument(
        "--stale-claim",
        type=float,
        metavar="SECONDS",
        default=DEFAULT_STALE_S,
        help="a run claimed by a driver whose heartbeat is older than this is taken over "
        f"(the driver died; default {DEFAULT_STALE_S:g}, at least {MIN_STALE_S:g}; a dead "
        "driver on this machine is detected at once)",
    )
    p.add_argument("--redo", action="store_true", help="compute every run again")
    p.add_argument(
        "--retry-failed", action="store_true", help="compute the runs stored as failed again"
    )


def add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="the runs of a TOML/JSON spec, resumable, on a process pool or Ray",
        description=(
            "Run every combination of a spec's tasks, arms, teachers, learners, seeds and "
            "grid of config overrides; keys: name, tasks, arms, teachers, learners, "
            "learner_settings, seeds ('0-9,100'), [overrides], [grid] (key = [values]). "
            "See docs/sweeps.md. Prints one line per run (a progress bar on a terminal) and "
            "the summary table."
        ),
        epilog=RUN_OPTIONS_EPILOG
        + " Overrides: --set KEY=VALUE (repeatable; VALUE is JSON: 0.02, true, [0.5, 0.1, "
        "0.3], or a bare string) adds to the spec's [overrides]; `lmds-bench list --keys` "
        "prints the keys with defaults.",
    )
    p.add_argument("spec", metavar="SPEC", help="a .toml or .json spec file")
    add_learner_options(p, several=True)
    add_perturb_options(p)
    add_run_options(p, None)
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    from envs.sweep.spec import load_spec

    spec = load_spec(args.spec)
    names, settings = learners_of(args)
    if names:  # --learner / --learners replace the spec's learners
        spec = dataclasses.replace(
            spec,
            learners=tuple(names),
            learner_settings={n: {**spec.learner_settings.get(n, {}), **settings} for n in names},
        )
    perturb = perturb_spec_fields(args)
    if perturb:  # --perturb replaces the spec's perturbation
        spec = dataclasses.replace(spec, **perturb)
    if args.out is None:
        args.out = f"results/sweeps/{spec.name}"
    return execute_spec(args, spec)


def _resume_command(args: argparse.Namespace) -> str:
    argv = [a for a in getattr(args, "argv", None) or [] if a not in ("--redo",)]
    if not argv:
        return "the same command again"
    if "--out" not in argv and not any(a.startswith("--out=") for a in argv):
        argv += ["--out", args.out]
    return shlex.join(["lmds-bench", *argv])


def execute_spec(args: argparse.Namespace, spec: Any, hook: Any = None) -> int:
    """Plan, check the outputs, run what the store lacks, print the summary from the store.

    Args:
        args: parsed options of :func:`add_run_options`.
        spec: the :class:`envs.sweep.spec.SweepSpec`.
        hook: a run hook; the runs then execute one by one in this process.

    Returns:
        The exit status: 0, 1 (a run of the plan failed, or the store could not be
        written mid-sweep: one line ``lmds-bench CMD: error: ...`` naming the file and the
        command that resumes) or 130 (interrupted).
    """
    from envs.exceptions import ConfigError, StoreError
    from envs.outputs.results import check_writable_file
    from envs.sweep.backends import InlineBackend, make_backend
    from envs.sweep.claims import check_stale_s
    from envs.sweep.spec import parse_seeds, plan
    from envs.sweep.store import Store

    changes: dict[str, Any] = {}
    if args.seeds is not None:
        changes["seeds"] = tuple(parse_seeds(args.seeds))
    if args.set:
        changes["overrides"] = {**spec.overrides, **parse_sets(args.set)}
    spec = dataclasses.replace(spec, **changes)
    if args.run_timeout is not None and not args.run_timeout > 0:
        raise ConfigError(f"--run-timeout must be > 0 seconds, got {args.run_timeout}")
    if args.redo and args.retry_failed:
        raise ConfigError("--redo already recomputes the failed runs; give one of the two")
    if args.out is None:
        raise ConfigError("--out DIR is required")
    stale_s = check_stale_s(getattr(args, "stale_claim", DEFAULT_STALE_S))
    jobs = plan(spec)
    store = Store(args.out)
    store.check()
    if args.json:
        check_writable_file(args.json, "--json file")
    if hook is not None:
        if args.run_timeout is not None:
            raise ConfigError("--run-timeout needs worker processes; drop it with --rerun")
        backend: Any = InlineBackend(hook)
    else:
        backend = make_backend(
            args.backend, workers=min(args.workers, max(1, len(jobs))), address=args.address
        )
    eprint(
        f"{spec.name}: {len(spec.seeds)} seed(s), store {args.out}"
        + (f", run timeout {args.run_timeout:g} s" if args.run_timeout else "")
    )
    try:
        return _run_and_summarise(args, spec, jobs, store, backend, stale_s)
    except StoreError as exc:
        from envs.sweep.store import run_key

        stored = len(store.records(jobs, [run_key(j) for j in jobs]))
        eprint(
            f"lmds-bench {getattr(args, 'command', 'sweep')}: error: {exc}; {stored} of "
            f"{len(jobs)} run(s) stored in {args.out}; make room or make the folder "
            f"writable, then resume with: {_resume_command(args)}"
        )
        return 1


def _run_and_summarise(
    args: argparse.Namespace, spec: Any, jobs: list[Any], store: Any, backend: Any, stale_s: float
) -> int:
    """Run the sweep, then print the summary from the store (and write ``--json``);
    the exit status as :func:`execute_spec` returns it. Raises StoreError."""
    from envs.exceptions import StoreError
    from envs.outputs.results import versions, write_json_atomic
    from envs.sweep.claims import os_reason
    from envs.sweep.runner import run_sweep
    from envs.sweep.summary import format_table, summarise_records

    outcome = run_sweep(
        jobs,
        store,
        backend,
        redo=args.redo,
        retry_failed=args.retry_failed,
        timeout=args.run_timeout,
        announce=eprint,
        stale_claim_s=stale_s,
    )
    if outcome.interrupted is not None:
        name = signal.Signals(outcome.interrupted).name
        stored = outcome.skipped + outcome.done + outcome.others
        eprint(
            f"interrupted by {name}: {stored} of {outcome.total} run(s) stored in {args.out}, "
            f"{outcome.total - stored} remain; resume with: {_resume_command(args)}"
        )
        return 130
    records = store.records(jobs, outcome.keys)
    summary = summarise_records(records)
    print()
    print(format_table(summary["summary"]))
    print(
        f"{summary['runs']} run(s) in the store, {summary['failed']} failed; this time "
        f"{outcome.done} computed, {outcome.skipped} skipped"
        + (f", {outcome.others} by other driver(s)" if outcome.others else "")
        + f", {outcome.wall_s:.1f} s on {backend.name} ({backend.workers} worker(s))"
    )
    if args.json:
        doc = {
            "spec": dataclasses.asdict(spec),
            **summary,
            "results": records,
            "store": str(args.out),
            "versions": versions(),
        }
        try:
            write_json_atomic(args.json, doc)
        except OSError as exc:
            raise StoreError(f"cannot write --json {args.json}: {os_reason(exc)}") from exc
        eprint(f"wrote {args.json}")
    if summary["failed"]:
        failed = [r for r in records if r["run_status"] != "ok"]
        for r in failed[:5]:
            err = r["error"]
            eprint(
                f"  failed: {r['task']} {r['arm']} {r['teacher']} seed {r['seed']}: "
                f"{r['run_status']} {err['type']}: {err['message']}"
            )
        return 1
    return 0
