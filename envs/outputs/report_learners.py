"""The report's learner comparison: tables and plots when the results hold several learners.

Task runs record ``learner`` (a run without it is ``gpmds``). When the runs hold more than
one learner, :func:`comparison_section` writes, per task and teacher, one table with a
row per (learner, arm) over the seeds, and one plot of what the learning cost
(``learners_<task>.png``: teacher time, points kept, learning time, query time). The
columns: converged (the loop ended on an episode that succeeded with no correction
absorbed: ``envs.teaching.loop.converged_episode``), solved (converged and at least 80 %
of the held-out evaluation succeeded; ``none`` converges on an episode the teacher saved,
since its corrections change nothing: read it with ``solved``), evaluation success,
episodes to convergence, teacher time, points kept, learning time per run
(``timings.learning_s``) and query time (``timings.query_s / timings.queries``). Then the
ranking with 95 % intervals (:func:`interval_section`).

LASA documents (``lmds-bench lasa --json``) hold a summary per method;
:func:`lasa_learner_rows` gathers one row per learner over all of them (linear once).
"""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from envs.outputs.report_data import _converged_of, _fmt, _num, _pct, _solved_of, learner_order
from envs.outputs.report_plots import Palette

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
    ("converged", ""),
    ("solved", ""),
    ("eval. success", ""),
    ("episodes to convergence", ""),
    ("teacher time", "s"),
    ("points kept", ""),
    ("learning time", "s"),
    ("query time", "µs"),
)


def learner_of(run: dict[str, Any]) -> str:
    """The run's learner name (``gpmds`` when the run does not record one)."""
    value = run.get("learner")
    return value if isinstance(value, str) and value else DEFAULT_LEARNER


def learners_in(runs: list[dict[str, Any]]) -> list[str]:
    """The learners of the runs in the report's order
    (:func:`envs.outputs.report_data.learner_order`)."""
    return learner_order(learner_of(r) for r in runs)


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
        ``runs``, ``converged`` (fraction), ``solved`` (fraction of the runs that record
        it, or, for version 1 documents made before the flag, let it be derived:
        converged and at least 80 % of the evaluation succeeded), ``eval. success``
        (mean fraction), ``episodes to convergence`` (median over the converged runs,
        None if none), ``teacher time`` [s], ``points kept``, ``learning time`` [s] per
        run (means), ``query time`` [us] per velocity call (mean). ``loop converged``
        and ``episodes to success`` repeat ``converged`` and ``episodes to convergence``
        under their former names (``lmds-bench table`` reads those).
    """
    ok = [s for s in (_converged_of(r) for r in rs) if s is not None]
    ets = [v for v in (_num(r.get("episodes_to_convergence")) for r in rs) if v is not None]
    solved = [_solved_of(r)[0] for r in rs]
    out = {
        "runs": len(rs),
        "converged": float(np.mean(ok)) if ok else None,
        "solved": _mean([None if s is None else float(s) for s in solved]),
        "eval. success": _mean([_num(r.get("evaluation_success_rate")) for r in rs]),
        "episodes to convergence": float(np.median(ets)) if ets else None,
        "teacher time": _mean([_num(r.get("correction_time_s")) for r in rs]),
        "points kept": _mean([_num(r.get("points_kept")) for r in rs]),
        "learning time": _mean([_learn_s(r) for r in rs]),
        "query time": _mean([_query_us(r) for r in rs]),
    }
    return out


def _by_task(runs: list[dict[str, Any]]) -> dict[str, dict[tuple[str, str], list[Any]]]:
    """``"task / teacher"`` -> (learner, arm) -> runs, learners in the report's order."""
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
    if name in ("converged", "solved", "eval. success"):
        return _pct(value)
    if name == "episodes to convergence":
        return _fmt(value, ".1f")
    if name == "points kept":
        return _fmt(value, ".0f")
    if name == "query time":
        return _fmt(value, ".1f")
    return _fmt(value, ".3g")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.-]+", "_", text).strip("_")


def comparison_section(
    runs: list[dict[str, Any]], out: Path, palette: Palette | None = None
) -> list[str]:
    """Markdown lines (and one PNG per task in ``out``) comparing the learners.

    Args:
        runs: the task runs.
        out: the report's folder.
        palette: the report's colours (default: those of ``runs``).

    Returns ``[]`` when the runs hold one learner only.
    """
    if len(learners_in(runs)) < 2:
        return []
    palette = palette or Palette.of(runs)
    heads = [f"{c} [{u}]" if u else c for c, u in COLUMNS]
    lines = [
        "## Learners compared",
        "",
        "Per task and teacher, one row per learner and arm over the seeds: converged "
        "(runs whose loop ended on an episode that succeeded with no correction absorbed), "
        "solved (converged, and at least 80 % of the held-out evaluation succeeded), "
        "evaluation success (mean), episodes to convergence (median over the converged "
        "runs), teacher time (correction time, mean), points kept, learning time per run "
        "and query time per velocity call (means); the plot draws the last four. Every "
        "learner receives the same correction pairs; what it keeps is its own selection.",
        "",
    ]
    for task, groups in _by_task(runs).items():
        rows = {key: figures(rs) for key, rs in groups.items()}
        png = _plot_comparison(task, rows, out / f"learners_{_slug(task)}.png", palette)
        lines += [f"### {task}", "", f"![what learning cost on {task}]({png.name})", ""]
        lines += ["| learner | arm | runs | " + " | ".join(heads) + " |"]
        lines += ["|---|---|---|" + "---|" * len(heads)]
        for (learner, arm), f in rows.items():
            cells = " | ".join(_cell(c, f[c]) for c, _ in COLUMNS)
            lines.append(f"| {learner} | {arm} | {f['runs']} | {cells} |")
        lines.append("")
    return lines + interval_section(runs, out, palette)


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


def interval_section(
    runs: list[dict[str, Any]], out: Path, palette: Palette | None = None
) -> list[str]:
    """The ranking with 95 % stratified-bootstrap intervals (:mod:`envs.outputs.
    leaderboard`) and its plots: ``learners_ranking.png`` (over all strata) and, when some
    stratum holds several runs of a learner, ``learners_eval_intervals.png`` (evaluation
    success per stratum and learner; with one run each its intervals would have no width
    and the headline figure already shows the values).

    Runs that record no ``solved`` flag or evaluation rate are left out (and counted);
    ``[]`` when fewer than two learners remain.
    """
    from envs.outputs.leaderboard import DEFAULT_BASELINE, compare

    usable = [r for r in runs if _rankable(r)]
    names = learners_in(usable)
    if len(names) < 2:
        return []
    palette = palette or Palette.of(runs)
    baseline = DEFAULT_BASELINE if DEFAULT_BASELINE in names else sorted(names)[0]
    rng = np.random.default_rng(REPORT_SEED)
    doc = compare(usable, rng=rng, baseline=baseline, reps=REPORT_REPS)
    ranking = _plot_ranking(doc, out / "learners_ranking.png", palette)
    most = max((e["runs"] for s in doc["per_stratum"] for e in s["learners"]), default=0)
    per = (
        _plot_eval_intervals(doc, out / "learners_eval_intervals.png", palette)
        if most > 1
        else None
    )
    left = len(runs) - len(usable)
    versions = {str((r.get("versions") or {}).get("lmds-bench")) for r in usable}
    lines = [
        "### Ranking with 95 % intervals",
        "",
        "Strata are task / arm / teacher; runs are resampled within each stratum "
        f"(stratified percentile bootstrap, {REPORT_REPS} resamples, seed {REPORT_SEED}). "
        "The plot: per learner over all strata, the interquartile mean of evaluation "
        "success over tasks x seeds, the mean evaluation success and solved rate (every "
        f"stratum weighed the same) and the probability of improvement over `{baseline}`"
        + (
            "; the second: evaluation success per stratum."
            if per is not None
            else ". **Every stratum holds one run per learner (one seed): nothing is "
            "resampled, the intervals have no width** and say nothing about the spread "
            "over seeds; more seeds give them one."
        )
        + " `lmds-bench compare` prints the same with the intervals in numbers "
        "(docs/compare.md)."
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
    ]
    if per is not None:
        lines += [f"![evaluation success per stratum with intervals]({per.name})", ""]
    return lines


def _base(label: str) -> str:
    """A leaderboard learner label without its settings (``name{k=v}`` -> ``name``)."""
    return label.split("{", 1)[0]


def _interval_bars(
    ax: Any,
    y: np.ndarray,
    figures: list[Any],
    colors: list[Any],
    blank: list[str] | None = None,
    marker: str = "o",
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
            fmt=marker,
            color=colors[i],
            ms=6,
            capsize=3,
            lw=1.6,
        )


def _plot_ranking(doc: dict[str, Any], path: Path, palette: Palette) -> Path:
    from envs.outputs.report_plots import _pct_axis, _pyplot, _save

    plt = _pyplot()
    rows = [r for r in doc["learners"] if r["rank"] is not None]
    n_strata = len(doc["strata"])
    names = [r["learner"] + ("*" if r["strata"] < n_strata else "") for r in rows]
    colors = [palette.color(_base(r["learner"])) for r in rows]
    panels = (
        ("iqm", "IQM of evaluation success"),
        ("evaluation_success", "mean evaluation success"),
        ("solved_rate", "solved rate"),
        ("probability_of_improvement", f"P(better than {doc['baseline']})"),
    )
    fig, axes = plt.subplots(
        1,
        len(panels),
        figsize=(3.2 * len(panels) + 1.5, 0.42 * len(rows) + 1.5),
        sharey=True,
        layout="constrained",
    )
    y = np.arange(len(rows))[::-1]
    for ax, (key, title) in zip(axes, panels, strict=True):
        blank = ["baseline" if r["learner"] == doc["baseline"] else "–" for r in rows]
        _interval_bars(ax, y, [r[key] for r in rows], colors, blank)
        if key == "probability_of_improvement":
            ax.axvline(0.5, color="0.5", lw=0.8, ls="--")
        ax.set_xlim(-0.05, 1.05)
        _pct_axis(ax)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, names, fontsize=9)
    axes[0].set_ylim(-0.7, len(rows) - 0.3)
    note = "  (* missing on some strata)" if any(n.endswith("*") for n in names) else ""
    wide = any(
        f is not None and f["high"] > f["low"] for r in rows for f in (r[k] for k, _ in panels)
    )
    what = "point and 95 % interval" if wide else "point (one run per stratum: no interval)"
    fig.suptitle(
        f"learners ranked by IQM, best on top: {what} over {n_strata} strata{note}",
        fontsize=11,
    )
    return _save(fig, path)


def _plot_eval_intervals(doc: dict[str, Any], path: Path, palette: Palette) -> Path:
    """Per task / teacher (and variant) a panel: per learner one point and 95 % interval
    per arm (marker), in the report's learner order."""
    from envs.outputs.report_plots import _grid, _pct_axis, _pyplot, _save

    plt = _pyplot()
    panels: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for s in doc["per_stratum"]:
        label = " / ".join(p for p in (s["task"], s["teacher"], s["variant"]) if p)
        panels[label].append(s)
    order = learner_order(_base(e["learner"]) for s in doc["per_stratum"] for e in s["learners"])
    labels = sorted(
        {e["learner"] for s in doc["per_stratum"] for e in s["learners"]},
        key=lambda n: (order.index(_base(n)), n),
    )
    arms = sorted({s["arm"] for s in doc["per_stratum"]})
    nrows, ncols = _grid(len(panels))
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(6.8 * ncols if ncols > 1 else 7.0, (0.75 + 0.3 * len(labels)) * nrows + 1.0),
        squeeze=False,
        sharey=True,
        layout="constrained",
    )
    y0 = np.arange(len(labels))[::-1].astype(float)
    step = 0.7 / max(len(arms), 1)
    colors = [palette.color(_base(n)) for n in labels]
    for ax, (label, strata) in zip(axes.flat, sorted(panels.items()), strict=False):
        for s in strata:
            j = arms.index(s["arm"])
            by = {e["learner"]: e for e in s["learners"]}
            figs = [(by.get(n) or {}).get("evaluation_success") for n in labels]
            y = y0 + 0.35 - step * (j + 0.5)
            blank = [" " for _ in labels]
            _interval_bars(ax, y, figs, colors, blank, marker=palette.marker(s["arm"]))
            for yi, n in zip(y, labels, strict=True):
                e = by.get(n)
                if e is not None and e["runs"]:
                    ax.annotate(f"n={e['runs']}", (1.07, yi), fontsize=6.5, va="center",
                                color="0.4")  # fmt: skip
        ax.set_xlim(-0.05, 1.22)
        _pct_axis(ax)
        ax.set_title(label, fontsize=10, fontweight="bold")
        ax.grid(axis="x", alpha=0.3)
        ax.set_yticks(y0, labels, fontsize=9)
        ax.set_ylim(-0.5, len(labels) - 0.5)
        ax.set_xlabel("evaluation success (held-out episodes)", fontsize=8)
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    fig.suptitle(
        "evaluation success per stratum: mean over the runs and 95 % interval", fontsize=11
    )
    Palette(tuple(order), tuple(arms)).legend(fig, learners=False, arms="marker")
    return _save(fig, path)


#: The columns the per-task plot draws (the rates are in the headline figure).
_COST_COLUMNS = ("teacher time", "points kept", "learning time", "query time")


def _plot_comparison(
    task: str, rows: dict[tuple[str, str], dict[str, Any]], path: Path, palette: Palette
) -> Path:
    """What learning cost on one task: teacher time, points kept, learning time and
    query time per learner (bars) and arm (hatching), 2 x 2 panels."""
    from envs.outputs.report_plots import _pyplot, _save, _scale

    plt = _pyplot()
    learners = learner_order(k[0] for k in rows)
    arms = sorted({k[1] for k in rows})
    units = dict(COLUMNS)
    fig, axes = plt.subplots(
        2,
        2,
        figsize=(10.0, 1.4 + 0.42 * len(learners) * 2),
        sharey=True,
        layout="constrained",
    )
    band = 0.82 / max(len(arms), 1)
    y0 = np.arange(len(learners))[::-1].astype(float)
    for ax, name in zip(axes.flat, _COST_COLUMNS, strict=True):
        values = []
        for j, arm in enumerate(arms):
            y = y0 + 0.41 - band * (j + 0.5)
            for k, learner in enumerate(learners):
                v = rows.get((learner, arm), {}).get(name)
                if v is None:
                    continue
                values.append(v)
                hatch = palette.hatch(arm)
                ax.barh(y[k], v, band * 0.92, color=palette.color(learner), hatch=hatch,
                        edgecolor="0.15" if hatch else "white",
                        linewidth=0.4 if hatch else 0.0)  # fmt: skip
                ax.text(v, y[k], f" {_cell(name, v)}", va="center", fontsize=7)
        # points and times of different learners span decades: a log axis then
        if _scale(ax, values, name != "teacher time", axis="x"):
            low = 0.0 if min(values) == 0 else min(values) / 3
            ax.set_xlim(low, max(values) * 6)  # room for the numbers
        elif values:
            ax.set_xlim(0, max(max(values), 1e-9) * 1.22)
        if not values:
            ax.text(0.5, 0.5, "not recorded", transform=ax.transAxes, ha="center",
                    color="0.45")  # fmt: skip
        unit = units[name]
        ax.set_title(f"{name} [{unit}]" if unit else name, fontsize=10)
        ax.grid(axis="x", alpha=0.3)
        ax.tick_params(axis="x", labelsize=8)
        for yy in y0[1:] + 0.5:
            ax.axhline(yy, color="0.88", lw=0.6)
    axes[0, 0].set_yticks(y0, learners)
    axes[0, 0].set_ylim(-0.5, len(learners) - 0.5)
    for ax in axes[:, 0]:
        ax.tick_params(axis="y", labelsize=9, length=0)
    fig.suptitle(f"{task}: what learning cost (per run, mean over seeds)", fontsize=11)
    Palette(tuple(learners), tuple(arms)).legend(fig, learners=False)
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
