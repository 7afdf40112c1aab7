"""``lmds-bench suite``: the built-in sweep (every task x arm x teacher over seeds 0-2)."""

from __future__ import annotations

import argparse
from typing import Any

from envs.commands.common import (
    TASK_EPILOG,
    add_learner_options,
    add_perturb_options,
    collect_overrides,
    learners_of,
    make_hook,
    perturb_spec_fields,
)
from envs.commands.sweep import RUN_OPTIONS_EPILOG, add_run_options, execute_spec
from envs.robot.arms import arm_names
from envs.sweep.summary import summarise_suite

__all__ = ["add_suite", "cmd_suite", "summarise_suite"]


def add_suite(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "suite",
        help="the built-in sweep: every task x arm x teacher over seeds 0-2, resumable",
        description=(
            "Run every task on every arm with each teacher profile over several seeds (the "
            "built-in spec of `lmds-bench sweep`), on a process pool or Ray; print one line "
            "per run as it finishes (a progress bar on a terminal) and a summary table "
            "(success rate, episodes to success, evaluation success rate, correction time, "
            "real-time factors), read from the store in --out."
        ),
        epilog=RUN_OPTIONS_EPILOG + " " + TASK_EPILOG + " Overrides apply to every task that "
        "has the key.",
    )
    p.add_argument("--tasks", default="all", help="comma-separated task names or 'all'")
    arms = ",".join(arm_names())
    p.add_argument("--arms", default=arms, help=f"comma-separated arms (default {arms})")
    p.add_argument(
        "--teachers", default="perfect,none", help="comma-separated profiles (default perfect,none)"
    )
    p.add_argument("--episodes", type=int, help="most training episodes per run")
    p.add_argument("--config", metavar="FILE.json", help="overrides from a JSON file")
    p.add_argument(
        "--rerun", metavar="PATH.rrd", help="rerun recording (runs one by one in this process)"
    )
    add_learner_options(p, several=True)
    add_perturb_options(p)
    add_run_options(p, "results/suite")
    p.set_defaults(func=cmd_suite)


def cmd_suite(args: argparse.Namespace) -> int:
    import dataclasses

    from envs.sweep.spec import suite_spec

    overrides = collect_overrides(argparse.Namespace(config=args.config, set=[]))
    if args.episodes is not None:
        overrides["max_episodes"] = args.episodes
    spec = dataclasses.replace(
        suite_spec(),
        tasks=tuple(t for t in args.tasks.split(",") if t) or ("all",),
        arms=tuple(a for a in args.arms.split(",") if a),
        teachers=tuple(t for t in args.teachers.split(",") if t),
        overrides=overrides,
        **_learner_fields(args),
        **perturb_spec_fields(args),
    )
    hook = make_hook(args.rerun)
    status = execute_spec(args, spec, hook=hook)
    if args.rerun and status != 130:
        from envs.commands.common import eprint

        eprint(f"wrote {args.rerun}")
    return status


def _learner_fields(args: argparse.Namespace) -> dict[str, Any]:
    """``learners`` and ``learner_settings`` of the spec from ``--learner(s)`` and
    ``--learner-set`` (the settings go to every learner named); ``{}`` when none is."""
    names, settings = learners_of(args)
    if not names:
        return {}
    return {
        "learners": tuple(names),
        "learner_settings": {n: dict(settings) for n in names} if settings else {},
    }
