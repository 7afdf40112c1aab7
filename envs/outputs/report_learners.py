"""The report's learner comparison: tables and plots when the results hold several learners.

Task runs (``lmds-bench run/suite/sweep --learner(s)``) record ``learner`` (a run without
it is ``gpmds``, the only learner before learners could be chosen). When the runs hold
more than one learner, :func:`comparison_section` writes, per task and teacher, one table
with a row per (learner, arm) over the seeds, and one plot (``learners_<task>.png``):
loop converged (the fraction of runs whose loop ended with a converged episode:
``envs.teaching.loop.converged_episode``), solved (converged and the held-out
evaluation mostly successful; for a learner that keeps nothing, such as ``none``, an
episode saved by the teacher converges too, since its corrections change nothing:
read it with ``solved``), evaluation success, episodes to success, teacher time (the
teacher's correction time), points kept, learning time per run (``timings.learning_s``)
and query time (``timings.query_s / timings.queries``, one velocity call).

LASA documents (``lmds-bench lasa --json``, ``benchmarks/lasa_learners.py --json``) hold a
summary per method; :func:`lasa_learner_rows` gathers one row per learner over all of
them (the linear baseline once).
"""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from envs.outputs.report_data import _converged_of, _fmt, _num, _pct

__all__ = [
    "DEFAULT_LEARNER",
    "comparison_section",
    "lasa_learner_rows",
    "learner_of",
    "learners_in",
]

#: The learner of a run that does not name one.
DEFAULT_LEARNER = "gpmds"

#: (column, unit) of the comparison, in table order.
COLUMNS = (
    ("loop converged", ""),
    ("solved", ""),
    ("eval. success", ""),
    ("episodes to success", ""),
    ("teacher time", "s"),
    ("points kept", ""),
    ("learning time", "s"),
    ("query time", "us"),
)


def learner_of(run: dict[str, Any]) -> str:
    """The run's learner name (``gpmds`` when the run does not record one)."""
    value = run.get("learner")
    return value if isinstance(value, str) and value else DEFAULT_LEARNER


def learners_in(runs: list[dict[str, Any]]) -> list[str]:
    """The learners of the runs, in order of first appearance."""
    return list(dict.fromkeys(learner_of(r) for r in runs))


def _mean(values: list[float | None]) -> float | None:
    nums = [v for v in values if v is not None]
    return float(np.mean(nums)) if nums else None


def _query_us(run: dict[str, Any]) -> float | None:
    t = run.get("timings") if isinstance(run.get("timings"), dict) else {}
    q, n = _num(t.get("query_s")), _num(t.get("queries"))
    return None if q is None or not n else 1e6 * q / n


def _learn_s(run: dict[str, Any]) -> float | None:
    t = run.get("timings") if isinstance(run.get("timings"), dict) else {}
    return _num(t.get("learning_s"))


def figures(rs: list[dict[str, Any]]) -> dict[str, Any]:
    """The comparison figures of a group of runs (same task, teacher, arm, learner).

    Returns:
        ``runs``, ``loop converged`` (fraction), ``solved`` (fraction of the runs that
        record it: converged and the evaluation mostly successful), ``eval. success``
        (mean fraction),
        ``episodes to success`` (median over the converged runs, None if none),
        ``teacher time`` [s], ``points kept``, ``learning time`` [s] per run (means),
        ``query time`` [us] per velocity call (mean).
    """
    ok = [s for s in (_converged_of(r) for r in rs) if s is not None]
    ets = [v for v in (_num(r.get("episodes_to_convergence")) for r in rs) if v is not None]
    return {
        "runs": len(rs),
        "loop converged": float(np.mean(ok)) if ok else None,
        "solved": _mean([_num(r.get("solved")) for r in rs]),
        "eval. success": _mean([_num(r.get("evaluation_success_rate")) for r in rs]),
        "episodes to success": float(np.median(ets)) if ets else None,
        "teacher time": _mean([_num(r.get("correction_time_s")) for r in rs]),
        "points kept": _mean([_num(r.get("points_kept")) for r in rs]),
        "learning time": _mean([_learn_s(r) for r in rs]),
        "query time": _mean([_query_us(r) for r in rs]),
    }


def _by_task(runs: list[dict[str, Any]]) -> dict[str, dict[tuple[str, str], list[Any]]]:
    """``"task / teacher"`` -> (learner, arm) -> runs, learners in first-seen order."""
    order = {n: i for i, n in enumerate(learners_in(runs))}
    out: dict[str, dict[tuple[str, str], list[Any]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        label = f"{r['task']} / {r.get('teacher', '?')}"
        out[label][(learner_of(r), str(r["arm"]))].append(r)
    return {
        t: dict(sorted(g.items(), key=lambda kv: (order[kv[0][0]], kv[0][1])))
        for t, g in sorted(out.items())
    }


def _cell(name: str, value: Any) -> str:
    if name in ("loop converged", "solved", "eval. success"):
        return _pct(value)
    if name == "episodes to success":
        return _fmt(value, ".1f")
    if name == "points kept":
        return _fmt(value, ".0f")
    if name == "query time":
        return _fmt(value, ".1f")
    return _fmt(value, ".3g")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.-]+", "_", text).strip("_")


def comparison_section(runs: list[dict[str, Any]], out: Path) -> list[str]:
    """Markdown lines (and one PNG per task in ``out``) comparing the learners.

    Returns ``[]`` when the runs hold one learner only.
    """
    if len(learners_in(runs)) < 2:
        return []
    heads = [f"{c} [{u}]" if u else c for c, u in COLUMNS]
    lines = [
        "## Learners compared",
        "",
        "Per task and teacher, one row per learner and arm over the seeds: loop converged "
        "(runs whose loop reached a converged episode), solved (converged with the "
        "held-out evaluation mostly successful), evaluation "
        "success (mean), episodes to success (median over the converged runs), teacher "
        "time (correction time, mean), points kept, learning time per run and query time "
        "per velocity call (means). Every learner receives the same correction pairs; "
        "what it keeps is its own selection.",
        "",
    ]
    for task, groups in _by_task(runs).items():
        rows = {key: figures(rs) for key, rs in groups.items()}
        png = _plot_comparison(task, rows, out / f"learners_{_slug(task)}.png")
        lines += [f"### {task}", "", f"![learners on {task}]({png.name})", ""]
        lines += ["| learner | arm | runs | " + " | ".join(heads) + " |"]
        lines += ["|---|---|---|" + "---|" * len(heads)]
        for (learner, arm), f in rows.items():
            cells = " | ".join(_cell(c, f[c]) for c, _ in COLUMNS)
            lines.append(f"| {learner} | {arm} | {f['runs']} | {cells} |")
        lines.append("")
    return lines + interval_section(runs, out)


#: Bootstrap resamples and seed of the report's intervals (``lmds-bench compare`` has
#: ``--reps`` and ``--seed``; its default is 10,000 resamples).
REPORT_REPS, REPORT_SEED = 2000, 0


def _rankable(run: dict[str, Any]) -> bool:
    rate = run.get("evaluation_success_rate")
    return (
        run.get("run_status", "ok") == "ok"
        and all(isinstance(run.get(k), str) for k in ("task", "arm", "teacher"))
        and isinstance(run.get("seed"), int)
        and isinstance(run.get("solved"), bool)
        and isinstance(rate, (int, float))
        and not isinstance(rate, bool)
        and 0 <= rate <= 1
    )


def interval_section(runs: list[dict[str, Any]], out: Path) -> list[str]:
    """The ranking with 95 % stratified-bootstrap intervals (:mod:`envs.outputs.
    leaderboard`) and two plots: ``learners_ranking.png`` (over all strata) and
    ``learners_eval_intervals.png`` (evaluation success per stratum and learner).

    Runs that record no ``solved`` flag or evaluation rate are left out (and counted);
    ``[]`` when fewer than two learners remain.
    """
    from envs.outputs.leaderboard import DEFAULT_BASELINE, compare

    usable = [r for r in runs if _rankable(r)]
    names = learners_in(usable)
    if len(names) < 2:
        return []
    baseline = DEFAULT_BASELINE if DEFAULT_BASELINE in names else sorted(names)[0]
    rng = np.random.default_rng(REPORT_SEED)
    doc = compare(usable, rng=rng, baseline=baseline, reps=REPORT_REPS)
    ranking = _plot_ranking(doc, out / "learners_ranking.png")
    per = _plot_eval_intervals(doc, out / "learners_eval_intervals.png")
    left = len(runs) - len(usable)
    versions = {str((r.get("versions") or {}).get("lmds-bench")) for r in usable}
    lines = [
        "### Ranking with 95 % intervals",
        "",
        "Strata are task / arm / teacher; runs are resampled within each stratum "
        f"(stratified percentile bootstrap, {REPORT_REPS} resamples, seed {REPORT_SEED}). "
        "The first plot: per learner over all strata, the interquartile mean of evaluation "
        "success over tasks x seeds, the mean evaluation success and solved rate (every "
        f"stratum weighed the same) and the probability of improvement over `{baseline}`; "
        "the second: evaluation success per stratum. `lmds-bench compare` prints the same with the "
        "intervals in numbers (docs/compare.md)."
        + (f" {left} run(s) without a solved flag or evaluation rate left out." if left else "")
        + (
            f" **The runs come from several lmds-bench versions ({', '.join(sorted(versions))})"
            ": compare refuses to rank them together.**"
            if len(versions) > 1
            else ""
        ),
        "",
        f"![ranking with intervals]({ranking.name})",
        "",
        f"![evaluation success per stratum with intervals]({per.name})",
        "",
    ]
    return lines


def _interval_bars(
    ax: Any, y: np.ndarray, figures: list[Any], color: Any, blank: list[str] | None = None
) -> None:
    """Points with horizontal 95 % interval bars; where a figure is None, the text of
    ``blank`` (default "–") in the middle."""
    for i, (yi, f) in enumerate(zip(y, figures, strict=True)):
        if f is None:
            text = blank[i] if blank else "–"
            ax.text(0.5, yi, text, ha="center", va="center", fontsize=8, color="0.35")
            continue
        ax.errorbar(
            f["value"],
            yi,
            xerr=[[f["value"] - f["low"]], [f["high"] - f["value"]]],
            fmt="o",
            color=color,
            ms=5,
            capsize=3,
            lw=1.6,
        )


def _plot_ranking(doc: dict[str, Any], path: Path) -> Path:
    from envs.outputs.report_plots import _pyplot, _save

    plt = _pyplot()
    rows = [r for r in doc["learners"] if r["rank"] is not None]
    n_strata = len(doc["strata"])
    names = [r["learner"] + ("*" if r["strata"] < n_strata else "") for r in rows]
    panels = (
        ("iqm", "IQM of evaluation success"),
        ("evaluation_success", "mean evaluation success"),
        ("solved_rate", "solved rate"),
        ("probability_of_improvement", f"P(better than {doc['baseline']})"),
    )
    fig, axes = plt.subplots(
        1, len(panels), figsize=(3.0 * len(panels) + 1.5, 0.45 * len(rows) + 1.6), sharey=True
    )
    y = np.arange(len(rows))[::-1]
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (ax, (key, title)) in enumerate(zip(axes, panels, strict=True)):
        blank = ["baseline" if r["learner"] == doc["baseline"] else "–" for r in rows]
        _interval_bars(ax, y, [r[key] for r in rows], cycle[k % len(cycle)], blank)
        if key == "probability_of_improvement":
            ax.axvline(0.5, color="0.5", lw=0.8, ls="--")
        ax.set_xlim(-0.04, 1.04)
        ax.set_title(title, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, names, fontsize=8)
    axes[0].set_ylim(-0.7, len(rows) - 0.3)
    note = "  (* missing on some strata)" if any(n.endswith("*") for n in names) else ""
    fig.suptitle(
        f"learners ranked by IQM, best on top: point and 95 % interval over {n_strata} "
        f"strata{note}",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, path)


def _plot_eval_intervals(doc: dict[str, Any], path: Path) -> Path:
    from envs.outputs.report_plots import _pyplot, _save

    plt = _pyplot()
    strata = doc["per_stratum"]
    order = [r["learner"] for r in doc["learners"]]
    cols = min(3, len(strata))
    nrows = -(-len(strata) // cols)
    fig, axes = plt.subplots(
        nrows,
        cols,
        figsize=(3.6 * cols + 1.2, (0.35 * len(order) + 1.2) * nrows),
        squeeze=False,
        sharey=True,
    )
    y = np.arange(len(order))[::-1]
    color = plt.rcParams["axes.prop_cycle"].by_key()["color"][0]
    for ax, s in zip(axes.flat, strata, strict=False):
        by = {e["learner"]: e for e in s["learners"]}
        figs = [(by.get(n) or {}).get("evaluation_success") for n in order]
        _interval_bars(ax, y, figs, color)
        for yi, n in zip(y, order, strict=True):
            e = by.get(n)
            if e is not None and e["runs"]:
                ax.annotate(f"n={e['runs']}", (1.03, yi), fontsize=6, va="center", color="0.4")
        ax.set_xlim(-0.04, 1.16)
        ax.set_title(s["label"], fontsize=8)
        ax.grid(axis="x", alpha=0.3)
    for ax in axes.flat[len(strata) :]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_yticks(y, order, fontsize=8)
        ax.set_ylim(-0.7, len(order) - 0.3)
    for ax in axes[-1, :]:
        ax.set_xlabel("evaluation success (fraction of held-out episodes)", fontsize=8)
    fig.suptitle(
        "evaluation success per stratum: mean over the runs and 95 % interval", fontsize=10
    )
    fig.tight_layout()
    return _save(fig, path)


def _plot_comparison(task: str, rows: dict[tuple[str, str], dict[str, Any]], path: Path) -> Path:
    from envs.outputs.report_plots import _arm_colors, _pyplot, _save

    plt = _pyplot()
    learners = list(dict.fromkeys(k[0] for k in rows))
    arms = sorted({k[1] for k in rows})
    colors = _arm_colors(arms)
    fig, axes = plt.subplots(1, len(COLUMNS), figsize=(2.3 * len(COLUMNS) + 1, 3.6))
    width = 0.8 / max(len(arms), 1)
    x = np.arange(len(learners))
    for ax, (name, unit) in zip(axes, COLUMNS, strict=True):
        for j, arm in enumerate(arms):
            vals = [rows.get((n, arm), {}).get(name) for n in learners]
            y = np.array([np.nan if v is None else v for v in vals], dtype=float)
            ax.bar(
                x - 0.4 + width * (j + 0.5), np.nan_to_num(y), width, color=colors[arm], label=arm
            )
        ax.set_xticks(x, learners, rotation=45, ha="right", fontsize=8)
        ax.set_title(f"{name} [{unit}]" if unit else name, fontsize=9)
        if name in ("learning time", "query time"):
            positive = any(
                (v := rows.get((n, a), {}).get(name)) is not None and v > 0
                for n in learners
                for a in arms
            )
            if positive:
                ax.set_yscale("log")
        if name in ("loop converged", "solved", "eval. success"):
            ax.set_ylim(0, 1.05)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{task}: learners compared", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def lasa_learner_rows(docs: list[dict[str, Any]]) -> list[str]:
    """One markdown row per learner over all LASA documents (``[]`` for fewer than two).

    A document's summary holds its learner's figures and those of the ``linear``
    baseline; the first of each method is shown, with the file it came from.
    """
    seen: dict[str, tuple[dict[str, Any], str]] = {}
    for doc in docs:
        summary = doc.get("summary")
        if not isinstance(summary, dict):
            continue
        for method, s in summary.items():
            if isinstance(s, dict) and method not in seen:
                seen[method] = (s, str(doc.get("_file", "?")))
    if len([m for m in seen if m != "linear"]) < 2:
        return []
    lines = [
        "| learner | success ID | success OOD | MRD ID | MRD OOD | MSE held-out (median) | "
        "reach | spurious [stable] (shapes) | points kept | learn [ms] | query [µs] | file |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method, (s, file) in seen.items():
        learn = _num(s.get("learn_s_mean"))
        spur = (
            f"{_fmt(s.get('spurious_total'))} [{_fmt(s.get('spurious_stable_total'))}] "
            f"({_fmt(s.get('shapes_with_spurious'))})"
            if "spurious_total" in s
            else "–"
        )
        lines.append(
            f"| {method} | {_pct(s.get('success_rate_id'))} | {_pct(s.get('success_rate_ood'))} "
            f"| {_fmt(s.get('mean_reference_distance_id'), '.4f')} "
            f"| {_fmt(s.get('mean_reference_distance_ood'), '.4f')} "
            f"| {_fmt(s.get('velocity_mse_heldout_median'), '.4f')} "
            f"| {_pct(s.get('reach_fraction_mean'))} | {spur} "
            f"| {_fmt(s.get('points_kept_mean'), '.0f')} "
            f"| {_fmt(None if learn is None else learn * 1e3, '.0f')} "
            f"| {_fmt(s.get('query_us_mean'), '.1f')} | `{file}` |"
        )
    return lines
