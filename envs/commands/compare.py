"""``lmds-bench compare``: rank the learners of result stores with confidence intervals.

Reads the run records of one or more stores (``lmds-bench suite/sweep --out`` folders),
groups them in strata (task x arm x teacher, see :mod:`envs.outputs.leaderboard`), and
prints per stratum and over all strata each learner's solved rate and evaluation
success, the IQM of evaluation success over tasks x seeds and the probability of
improvement over a baseline, each with a 95 % stratified-bootstrap interval
(:mod:`envs.outputs.stats`: ``scipy.stats.bootstrap`` with one sample per stratum,
percentile intervals; see there why scipy rather than rliable). ``--json`` writes the
versioned document, ``--markdown`` the leaderboard page (``docs/leaderboard.md``), both
atomically. Bad input (a path that is no store, a store without runs, an unknown
baseline or name, runs of several lmds-bench versions) is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
from pathlib import Path
from typing import Any

from envs.commands.common import check_output_paths, eprint, non_negative_int, positive_int

__all__ = ["add_compare", "cmd_compare", "format_markdown", "format_text"]

_FIGURES = (
    ("iqm", "IQM eval. success"),
    ("evaluation_success", "eval. success"),
    ("solved_rate", "solved rate"),
)


def add_compare(sub: argparse._SubParsersAction) -> None:
    from envs.outputs.stats import DEFAULT_REPS

    p = sub.add_parser(
        "compare",
        help="rank the learners of result stores, with 95 %% bootstrap intervals",
        description=(
            "Rank the learners found in the stores (folders of run records from `lmds-bench "
            "suite/sweep --out`): per stratum (task x arm x teacher) and over all strata, the "
            "solved rate (converged and >= 80 % of the held-out evaluation passed), the "
            "evaluation success (fraction of held-out episodes that succeeded, per run), the "
            "interquartile mean (IQM) of evaluation success over tasks x seeds and the "
            "probability of improvement over --baseline, each with a 95 % stratified-"
            "bootstrap interval (runs resampled within each stratum; Agarwal et al., NeurIPS "
            "2021). Learners are ranked by IQM, best first; one missing on some strata is "
            "ranked over those it has and marked *. Runs with a perturbed evaluation "
            "(--perturb) add their perturbed success per profile and scale, with the same "
            "intervals (not ranked). See docs/compare.md."
        ),
    )
    p.add_argument("stores", metavar="STORE", nargs="+", help="folders of run records")
    p.add_argument(
        "--baseline",
        metavar="NAME",
        help="the learner the probability of improvement is taken against (default gpmds)",
    )
    p.add_argument("--tasks", metavar="A,B", help="only these tasks (default: all in the stores)")
    p.add_argument("--arms", metavar="A,B", help="only these arms (default: all)")
    p.add_argument("--teachers", metavar="A,B", help="only these teachers (default: all)")
    p.add_argument(
        "--seeds", metavar="SEEDS", help="only these seeds, e.g. 0-4 or 0-9,100 (default: all)"
    )
    p.add_argument(
        "--reps",
        type=positive_int,
        default=DEFAULT_REPS,
        help=f"bootstrap resamples per interval, >= 1 (default {DEFAULT_REPS})",
    )
    p.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help="seed of the bootstrap's generator, >= 0 (default 0): same runs, same numbers",
    )
    p.add_argument("--json", metavar="PATH", help="write the comparison as JSON (atomically)")
    p.add_argument(
        "--markdown",
        metavar="PATH",
        help="write the leaderboard page (e.g. docs/leaderboard.md), atomically",
    )
    p.add_argument(
        "--note",
        metavar="TEXT",
        help="a sentence put under the page's title (e.g. what the stores are)",
    )
    p.set_defaults(func=cmd_compare)


def _names(text: str | None, option: str) -> list[str] | None:
    from envs.exceptions import ConfigError

    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ConfigError(f"{option} names nothing; give comma-separated names")
    return names


def _seeds(text: str | None) -> list[int] | None:
    if text is None:
        return None
    from envs.sweep.spec import parse_seeds

    return list(parse_seeds(text))


def _commit() -> str:
    """The checkout's commit (``+ changes`` when its tree differs), or ``unknown``."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if head.returncode != 0:
        return "unknown"
    return head.stdout.strip() + (" (with uncommitted changes)" if dirty.stdout.strip() else "")


def _ranges(values: list[int]) -> str:
    """``0-2,5`` for [0, 1, 2, 5]."""
    vs = sorted(set(values))
    out: list[str] = []
    i = 0
    while i < len(vs):
        j = i
        while j + 1 < len(vs) and vs[j + 1] == vs[j] + 1:
            j += 1
        out.append(str(vs[i]) if i == j else f"{vs[i]}-{vs[j]}")
        i = j + 1
    return ",".join(out)


def cmd_compare(args: argparse.Namespace) -> int:
    import numpy as np

    from envs.outputs.leaderboard import check_runs, compare, load_stores, select
    from envs.outputs.results import write_json_atomic
    from envs.versions import versions

    check_output_paths([("--json", args.json), ("--markdown", args.markdown)])
    runs, stores = load_stores(args.stores)
    runs = select(
        runs,
        _names(args.tasks, "--tasks"),
        _names(args.arms, "--arms"),
        _names(args.teachers, "--teachers"),
        _seeds(args.seeds),
    )
    check_runs(runs)
    doc = compare(
        runs, rng=np.random.default_rng(args.seed), baseline=args.baseline, reps=args.reps
    )
    argv = getattr(args, "argv", None) or ["compare", *args.stores]
    ok = [r for r in runs if r.get("run_status", "ok") == "ok"]
    doc["source"] = {
        "stores": stores,
        "runs": len(ok),
        "failed": len(runs) - len(ok),
        "lmds_bench_versions": sorted(
            {str((r.get("versions") or {}).get("lmds-bench", "unknown")) for r in runs}
        ),
        "tasks": sorted({str(r["task"]) for r in runs}),
        "arms": sorted({str(r["arm"]) for r in runs}),
        "teachers": sorted({str(r["teacher"]) for r in runs}),
        "seeds": _ranges([int(r["seed"]) for r in runs]),
        "seed": args.seed,
        "commit": _commit(),
        "command": "lmds-bench " + shlex.join(argv),
        "note": args.note,
    }
    doc["versions"] = versions()
    print(format_text(doc))
    if args.json:
        write_json_atomic(args.json, doc)
        eprint(f"wrote {args.json}")
    if args.markdown:
        from lmds._io import atomic_write_bytes

        path = Path(args.markdown)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, format_markdown(doc).encode())
        eprint(f"wrote {args.markdown}")
    return 0


# ---------------------------------------------------------------------------- tables
def _cell(value: dict[str, float] | None) -> str:
    if value is None:
        return "–"
    return f"{value['value']:.2f} [{value['low']:.2f}, {value['high']:.2f}]"


def _perturbed_keys(doc: dict[str, Any]) -> list[tuple[str, float]]:
    """The (profile, scale) of every perturbed-success figure in the document, sorted."""
    rows = [*doc["learners"], *(e for s in doc["per_stratum"] for e in s["learners"])]
    figs = [f for r in rows for f in r.get("perturbed_success") or []]
    return sorted({(f["profile"], f["scale"]) for f in figs})


def _perturbed_head(keys: list[tuple[str, float]]) -> list[str]:
    return [f"{p} x{s:g} success" for p, s in keys]


def _perturbed_cells(row: dict[str, Any], keys: list[tuple[str, float]]) -> list[str]:
    """The row's perturbed success per key, ``value [low, high]`` (``–`` without)."""
    figs = {(f["profile"], f["scale"]): f for f in row.get("perturbed_success") or []}
    return [_cell(figs.get(k)) for k in keys]


def _overall_rows(doc: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    base = doc["baseline"]
    n_strata = len(doc["strata"])
    keys = _perturbed_keys(doc)
    head = ["rank", "learner", "strata", "runs", "failed"]
    head += [name for _, name in _FIGURES] + _perturbed_head(keys) + [f"P(better than {base})"]
    rows = []
    for row in doc["learners"]:
        mark = "*" if row["strata"] < n_strata else ""
        poi = "baseline" if row["learner"] == base else _cell(row["probability_of_improvement"])
        if row["learner"] != base and row["probability_of_improvement"] is not None:
            if row["shared_strata"] < n_strata:
                poi += f" (on {row['shared_strata']})"
        rank = "–" if row["rank"] is None else str(row["rank"])
        cells = [rank, row["learner"] + mark, f"{row['strata']}/{n_strata}", str(row["runs"])]
        cells += [str(row["failed"])] + [_cell(row[key]) for key, _ in _FIGURES]
        cells += _perturbed_cells(row, keys) + [poi]
        rows.append(cells)
    return head, rows


def _stratum_rows(doc: dict[str, Any], stratum: dict[str, Any]) -> tuple[list[str], list[list]]:
    base = doc["baseline"]
    keys = _perturbed_keys(doc)
    head = ["learner", "runs", "failed", "seeds", "eval. success", "solved rate"]
    head += _perturbed_head(keys) + [f"P(better than {base})"]
    rows = []
    for e in stratum["learners"]:
        if e["learner"] == base:
            poi = "baseline"
        elif e["runs"] and e["probability_of_improvement"] is None:
            poi = f"– (no {base} run)"
        else:
            poi = _cell(e["probability_of_improvement"])
        seeds = _ranges(e["seeds"]) or "–"
        rows.append(
            [e["learner"], str(e["runs"]), str(e["failed"]), seeds]
            + [_cell(e["evaluation_success"]), _cell(e["solved_rate"])]
            + _perturbed_cells(e, keys)
            + [poi]
        )
    present = {e["learner"] for e in stratum["learners"]}
    for row in doc["learners"]:
        if row["learner"] not in present:
            missing = ["missing"] * (2 + len(keys))
            rows.append([row["learner"], "0", "0", "–", *missing, "–"])
    return head, rows


_LEFT = {"learner"}


def _aligned(head: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]

    def line(cells: list[str]) -> str:
        out = [
            c.ljust(w) if head[i] in _LEFT else c.rjust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        return "  ".join(out).rstrip()

    return [line(head), "-" * len(line(head)), *(line(r) for r in rows)]


def _missing_notes(doc: dict[str, Any]) -> list[str]:
    out = []
    for row in doc["learners"]:
        if row["rank"] is None:
            out.append(f"{row['learner']}: every run failed; not ranked")
        elif row["missing_strata"]:
            out.append(
                f"{row['learner']}* has no run on {', '.join(row['missing_strata'])}; "
                "ranked over the strata it has"
            )
    for s in doc.get("failed_strata", []):
        out.append(f"{s['label']}: only failed runs ({s['failed']}); left out")
    return out


def _intro(doc: dict[str, Any]) -> str:
    src = doc["source"]
    return (
        f"{src['runs']} run(s) ({src['failed']} failed, left out) from "
        f"{len(src['stores'])} store(s); {len(doc['strata'])} strata (task / arm / teacher); "
        f"baseline {doc['baseline']}; {doc['confidence']:.0%} {doc['method']} intervals, "
        f"{doc['reps']} resamples, seed {src['seed']}"
    )


def format_text(doc: dict[str, Any]) -> str:
    """The comparison as aligned plain-text tables (``value [low, high]``)."""
    lines = [_intro(doc), "", "Over all strata (means over strata, IQM over tasks x seeds):"]
    lines += _aligned(*_overall_rows(doc))
    lines += [f"  {n}" for n in _missing_notes(doc)]
    for s in doc["per_stratum"]:
        lines += ["", s["label"]]
        lines += _aligned(*_stratum_rows(doc, s))
    return "\n".join(lines)


def _md_table(head: list[str], rows: list[list[str]]) -> list[str]:
    esc = [[c.replace("|", "\\|").replace("*", "\\*") for c in r] for r in [head, *rows]]
    return [
        "| " + " | ".join(esc[0]) + " |",
        "|" + "---|" * len(head),
        *("| " + " | ".join(r) + " |" for r in esc[1:]),
    ]


def format_markdown(doc: dict[str, Any]) -> str:
    """The leaderboard page: where it comes from and how to regenerate it, then tables."""
    src = doc["source"]
    lines = [
        "# Leaderboard",
        "",
        "<!-- Generated by `lmds-bench compare`; do not edit by hand: run the command below. -->",
        "",
    ]
    if src.get("note"):
        lines += [src["note"], ""]
    stores = ", ".join(
        f"`{s['path']}` ({s['runs']} run(s), {s['failed']} failed)" for s in src["stores"]
    )
    lines += [
        f"- Stores: {stores}.",
        f"- Runs: {src['runs']} ({src['failed']} failed, left out), written by lmds-bench "
        f"{', '.join(src['lmds_bench_versions'])} (runs record the version, not a commit); "
        f"page generated at commit `{src['commit']}`.",
        f"- Tasks: {', '.join(src['tasks'])}; arms: {', '.join(src['arms'])}; teachers: "
        f"{', '.join(src['teachers'])}; seeds: {src['seeds']}.",
        f"- Statistics: {doc['confidence']:.0%} {doc['method']} intervals, {doc['reps']} "
        f"resamples, seed {src['seed']}; baseline `{doc['baseline']}`. How to read them: "
        "[compare.md](compare.md).",
        f"- Regenerate: `{src['command']}`",
        "",
        "## Over all strata",
        "",
        "Ranked by the IQM of evaluation success over tasks x seeds; the means weigh every "
        "stratum (task / arm / teacher) the same. `value [low, high]`: the point estimate "
        "and its 95 % interval.",
        "",
        *_md_table(*_overall_rows(doc)),
        "",
    ]
    notes = _missing_notes(doc)
    if notes:
        lines += [*(f"- {n.replace('*', chr(92) + '*')}" for n in notes), ""]
    lines += ["## Per stratum", ""]
    for s in doc["per_stratum"]:
        lines += [f"### {s['label']}", "", *_md_table(*_stratum_rows(doc, s)), ""]
    return "\n".join(lines)
