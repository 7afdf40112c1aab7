"""The report's PNG plots (matplotlib, Agg backend), written through a temporary name.

Task-run figures: one panel per ``task / teacher`` in a grid of at most three columns,
about 1600 x 1000 px for six tasks and seven learners; learners differ by colour, the same
in every figure (:class:`Palette`, one legend), arms by hatching (bars) or marker (points).
"""

from __future__ import annotations

import math
import os
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envs.outputs.report_data import (
    _cells,
    _converged_of,
    _error_of,
    _learner,
    _num,
    _points_of,
    _solved_of,
    _task_label,
    learner_order,
    summarise,
)

#: Dots per inch of every PNG: a figure of w x h inches is 100 w x 100 h pixels.
DPI = 100

#: Fixed colours of the built-in learners (the registry's names), so that a learner has
#: the same colour in every report; ``none`` (no learning) is grey.
_FIXED_COLORS = {
    "gpmds": "#1f77b4",
    "gpmds-dense": "#17becf",
    "additive-gp": "#9467bd",
    "gmr": "#ff7f0e",
    "seds": "#2ca02c",
    "lpv-ds": "#d62728",
    "none": "#7f7f7f",
}
#: Colours of the other learners, in the sorted order of their names.
_MORE_COLORS = ("#8c564b", "#e377c2", "#bcbd22", "#393b79", "#637939", "#843c39", "#7b4173")
_HATCHES = ("", "///", "..", "xx", "\\\\\\", "++")
_MARKERS = ("o", "s", "^", "D", "v", "P")


@dataclass(frozen=True)
class Palette:
    """How learners and arms are drawn, the same in every figure of one report.

    Attributes:
        learners: the learners, in the report's order (:func:`learner_order`).
        arms: the arms, sorted.
    """

    learners: tuple[str, ...]
    arms: tuple[str, ...]

    @classmethod
    def of(cls, runs: Iterable[dict[str, Any]]) -> Palette:
        """The palette of the learners and arms of ``runs``."""
        runs = list(runs)
        return cls(
            tuple(learner_order(_learner(r) for r in runs)),
            tuple(sorted({str(r["arm"]) for r in runs})),
        )

    def color(self, learner: str) -> str:
        """The learner's colour (a ``#rrggbb`` string); a variant ``name{k=v}`` of a
        built-in learner not otherwise coloured gets the next free colour."""
        if learner in _FIXED_COLORS:
            return _FIXED_COLORS[learner]
        others = [n for n in self.learners if n not in _FIXED_COLORS]
        i = others.index(learner) if learner in others else len(others)
        return _MORE_COLORS[i % len(_MORE_COLORS)]

    def hatch(self, arm: str) -> str:
        return _HATCHES[self.arms.index(arm) % len(_HATCHES)] if arm in self.arms else ""

    def marker(self, arm: str) -> str:
        return _MARKERS[self.arms.index(arm) % len(_MARKERS)] if arm in self.arms else "o"

    def legend(self, fig: Any, *, learners: bool = True, arms: str = "hatch", **kw: Any) -> Any:
        """One figure legend: a colour patch per learner, a hatch (``arms="hatch"``) or
        marker (``"marker"``) per arm, nothing for the arms with ``arms=""``."""
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        handles: list[Any] = []
        if learners:
            handles += [Patch(facecolor=self.color(n), label=n) for n in self.learners]
        if arms == "hatch" and len(self.arms) > 1:
            handles += [
                Patch(facecolor="white", edgecolor="0.25", hatch=self.hatch(a), label=f"arm {a}")
                for a in self.arms
            ]
        elif arms == "marker":
            handles += [
                Line2D([], [], ls="", marker=self.marker(a), color="0.25", label=f"arm {a}")
                for a in self.arms
            ]
        if not handles:
            return None
        options = {"loc": "outside lower center", "ncols": min(len(handles), 9), "fontsize": 9}
        options.update(kw)
        return fig.legend(handles=handles, frameon=False, **options)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI` with a palette of 256 colours (a quarter of
    the bytes, no visible change on these plots) through a temporary name; close it."""
    import io

    from PIL import Image

    plt = _pyplot()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    plt.close(fig)
    buf.seek(0)
    with Image.open(buf) as im:
        small = im.convert("RGB").quantize(colors=256, method=Image.Quantize.FASTOCTREE)
    tmp = path.with_name(f".{path.name}.tmp")
    small.save(tmp, format="PNG", optimize=True)
    os.replace(tmp, path)
    return path


def _grid(n: int) -> tuple[int, int]:
    """(rows, columns) of a grid of ``n`` task panels: one column for one task, two up to
    six tasks, three beyond."""
    cols = 1 if n <= 1 else 2 if n <= 6 else 3
    return -(-max(n, 1) // cols), cols


def _pct_axis(ax: Any, axis: str = "x") -> None:
    ticks = [0.0, 0.5, 1.0]
    labels = ["0", "50%", "100%"]
    if axis == "x":
        ax.set_xticks(ticks, labels, fontsize=8)
    else:
        ax.set_yticks(ticks, labels, fontsize=8)


def _tasks_of(runs: list[dict[str, Any]]) -> list[str]:
    return sorted({_task_label(r) for r in runs})


# ---------------------------------------------------------------------------- headline
def _plot_headline(runs: list[dict[str, Any]], path: Path, palette: Palette) -> Path:
    """Per task a pair of panels sharing the learners' axis: the solved rate (solved
    runs / runs, the count written at the bar) and the mean evaluation success, one bar
    per learner and arm."""
    plt = _pyplot()
    cells = _cells(runs)
    tasks = _tasks_of(runs)
    learners, arms = palette.learners, palette.arms
    nrows, ncols = _grid(len(tasks))
    band = 0.82 / max(len(arms), 1)  # bar thickness within a learner's band of 1
    panel_h = 0.55 + 0.13 * len(learners) * max(len(arms), 1) + 0.35
    width = 7.6 * ncols if ncols > 1 else 8.0
    fig = plt.figure(figsize=(width, panel_h * nrows + 1.0), layout="constrained")
    subs = np.atleast_1d(fig.subfigures(nrows, ncols, squeeze=False).ravel())
    y0 = np.arange(len(learners))[::-1].astype(float)  # first learner on top
    for sub, task in zip(subs, tasks, strict=False):
        axes = sub.subplots(1, 2, sharey=True)
        sub.suptitle(task, fontsize=10, fontweight="bold")
        for j, arm in enumerate(arms):
            y = y0 + 0.41 - band * (j + 0.5)
            for k, learner in enumerate(learners):
                rs = cells.get((task, learner, arm))
                if not rs:
                    for ax in axes:
                        ax.text(0.02, y[k], f"no run on {arm}", va="center", fontsize=6.5,
                                color="0.45")  # fmt: skip
                    continue
                s = summarise(rs)
                style = {
                    "height": band * 0.92,
                    "color": palette.color(learner),
                    "hatch": palette.hatch(arm),
                    "edgecolor": "white" if not palette.hatch(arm) else "0.15",
                    "linewidth": 0.0 if not palette.hatch(arm) else 0.4,
                }
                done, known = s.solved
                if known:
                    axes[0].barh(y[k], done / known, **style)
                    axes[0].text(done / known + 0.02, y[k], f"{done}/{known}", va="center",
                                 fontsize=7)  # fmt: skip
                else:
                    axes[0].text(0.02, y[k], "not recorded", va="center", fontsize=6.5,
                                 color="0.45")  # fmt: skip
                if s.evaluation is not None:
                    axes[1].barh(y[k], s.evaluation, **style)
                    axes[1].text(s.evaluation + 0.02, y[k], f"{s.evaluation:.0%}",
                                 va="center", fontsize=7)  # fmt: skip
                else:
                    axes[1].text(0.02, y[k], "not recorded", va="center", fontsize=6.5,
                                 color="0.45")  # fmt: skip
        for ax, title in zip(axes, ("solved (runs)", "evaluation success (mean)"), strict=True):
            ax.set_xlim(0, 1.28)
            _pct_axis(ax)
            ax.set_title(title, fontsize=9)
            ax.grid(axis="x", alpha=0.3)
            ax.axvline(1.0, color="0.6", lw=0.6)
            for yy in y0[1:] + 0.5:
                ax.axhline(yy, color="0.88", lw=0.6)
        axes[0].set_yticks(y0, learners, fontsize=9)
        axes[0].set_ylim(-0.5, len(learners) - 0.5)
        axes[0].tick_params(axis="y", length=0)
    for sub in subs[len(tasks) :]:
        sub.set_visible(False)
    fig.suptitle(
        "solved (converged, and at least 80 % of the held-out evaluation passed) and "
        "evaluation success, per task, learner and arm",
        fontsize=11,
    )
    palette.legend(fig, learners=len(learners) > 1)
    return _save(fig, path)


# ---------------------------------------------------------------------------- episodes
def _plot_episodes(runs: list[dict[str, Any]], path: Path, palette: Palette) -> Path:
    """Per task, episodes to convergence of every run, one row per learner (arms side by
    side): filled when the run was solved, hollow when it converged but failed the
    evaluation, a cross in the "never" column when it did not converge."""
    plt = _pyplot()
    cells = _cells(runs)
    tasks = _tasks_of(runs)
    learners, arms = palette.learners, palette.arms
    nrows, ncols = _grid(len(tasks))
    panel_h = 0.75 + 0.3 * len(learners)
    width = 6.8 * ncols if ncols > 1 else 7.0
    fig, axes = plt.subplots(nrows, ncols, figsize=(width, panel_h * nrows + 1.0),
                             squeeze=False, layout="constrained")  # fmt: skip
    y0 = np.arange(len(learners))[::-1].astype(float)
    step = 0.7 / max(len(arms), 1)
    for ax, task in zip(axes.flat, tasks, strict=False):
        here = [r for r in runs if _task_label(r) == task]
        limit = max(
            [int(v) for r in here if (v := _num((r.get("config") or {}).get("max_episodes")))]
            + [int(v) for r in here if (v := _num(r.get("episodes_to_convergence")))]
            + [1]
        )
        never = limit + 1.5
        for j, arm in enumerate(arms):
            dy = 0.35 - step * (j + 0.5)
            for k, learner in enumerate(learners):
                for i, r in enumerate(cells.get((task, learner, arm), [])):
                    ets = _num(r.get("episodes_to_convergence"))
                    solved, _ = _solved_of(r)
                    x = never if ets is None or not _converged_of(r) else ets
                    jitter = 0.08 * ((i % 5) - 2) if i else 0.0
                    color = palette.color(learner)
                    if x == never:
                        style = {"marker": "x", "color": color}
                    else:
                        face = color if solved else "white"
                        style = {"marker": palette.marker(arm), "facecolor": face,
                                 "edgecolor": color}  # fmt: skip
                    ax.scatter(x + jitter, y0[k] + dy, s=34, zorder=3, linewidth=1.3, **style)
        ax.axvline(limit + 0.75, color="0.5", lw=0.7, ls=":")
        ticks = list(range(1, limit + 1, max(1, math.ceil(limit / 8))))
        ax.set_xticks([*ticks, never], [str(t) for t in ticks] + ["never"], fontsize=8)
        ax.set_xlim(0.4, never + 0.6)
        ax.set_yticks(y0, learners, fontsize=9)
        ax.set_ylim(-0.5, len(learners) - 0.5)
        ax.set_title(task, fontsize=10, fontweight="bold")
        ax.grid(axis="x", alpha=0.3)
        ax.set_xlabel("training episodes to convergence", fontsize=8)
    for ax in axes.flat[len(tasks) :]:
        ax.set_visible(False)
    fig.suptitle(
        "episodes to convergence per run (filled: solved; hollow: converged, evaluation "
        "below 80 %; x: never converged)",
        fontsize=11,
    )
    palette.legend(fig, learners=len(learners) > 1, arms="marker")
    return _save(fig, path)


# ---------------------------------------------------------------------------- curves
def _curves(rs: list[dict[str, Any]], getter: Callable[[dict[str, Any]], float | None]) -> (
    dict[int, list[float]]
):  # fmt: skip
    """Training episode number (1-based) -> the values of ``getter(episode)`` over the
    runs ``rs`` that reached that episode (evaluation episodes left out)."""
    by_ep: dict[int, list[float]] = defaultdict(list)
    for r in rs:
        eps = r.get("episodes")
        if not isinstance(eps, list):
            continue
        for i, ep in enumerate(eps):
            if not isinstance(ep, dict) or ep.get("phase", "train") != "train":
                continue
            v = getter(ep)
            if v is not None:
                idx = ep.get("episode", i)
                by_ep[(int(idx) if isinstance(idx, (int, float)) else i) + 1].append(v)
    return dict(sorted(by_ep.items()))


def _constant(values: Sequence[float]) -> bool:
    return len(values) > 0 and max(values) - min(values) <= 1e-12 * max(1.0, abs(max(values)))


@dataclass(frozen=True)
class Quantity:
    """A per-episode quantity of the learning curves: file, axis label and getter."""

    file: str
    label: str
    getter: Callable[[dict[str, Any]], float | None]
    log: bool = False


#: The learning curves drawn, one figure each.
QUANTITIES = (
    Quantity("learning_points.png", "points kept after the episode", _points_of, log=True),
    Quantity(
        "learning_tracking_error.png",
        "tracking error |v - v_cmd| / |v_cmd| (episode mean)",
        _error_of,
        log=True,
    ),
    Quantity(
        "learning_teacher_time.png",
        "teacher's correction time in the episode [s]",
        lambda ep: _num(ep.get("correction_time_s")),
    ),
)


def _scale(ax: Any, values: list[float], log: bool, axis: str = "y") -> bool:
    """A logarithmic ``axis`` ("x" or "y") for ``log`` quantities spanning more than a
    factor 20 (linear up to the smallest non-zero value when some are zero), plain
    numbers on its ticks. Returns whether the axis became logarithmic."""
    positive = [v for v in values if v > 0]
    if not log or not positive or min(values) < 0 or max(positive) / min(positive) <= 20:
        return False
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    set_scale, set_ticks = (ax.set_xscale, ax.set_xticks) if axis == "x" else (
        ax.set_yscale, ax.set_yticks)  # fmt: skip
    target = ax.xaxis if axis == "x" else ax.yaxis
    lo, hi = min(positive), max(positive)
    if min(values) == 0:
        set_scale("symlog", linthresh=lo, linscale=1.0)
        first = math.floor(math.log10(lo))  # its tick only if clear of 0's
        first += 10.0**first < lo / 2
        decades = range(first, math.ceil(math.log10(hi)) + 1)
        set_ticks([0.0] + [10.0**k for k in decades])
    else:
        set_scale("log")
        subs = (1.0, 2.0, 5.0) if hi / lo < 1e3 else (1.0,)
        target.set_major_locator(LogLocator(subs=subs))
    target.set_major_formatter(
        FuncFormatter(lambda v, _: f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.3g}")
    )
    target.set_minor_formatter(NullFormatter())
    return True


def _band(values: list[float]) -> tuple[float, float, float]:
    """(median, low, high): the range below five values, the interquartile range from
    five on."""
    v = np.asarray(values, dtype=float)
    if len(v) < 5:
        return float(np.median(v)), float(v.min()), float(v.max())
    lo, med, hi = np.quantile(v, [0.25, 0.5, 0.75])
    return float(med), float(lo), float(hi)


def _plot_curves(
    runs: list[dict[str, Any]], path: Path, palette: Palette, quantity: Quantity
) -> Path | str | None:
    """Per task, one line per learner over the training episodes: the median over its
    runs (seeds and arms) still training at that episode, with a band (range, or the
    interquartile range from five runs on).

    Returns:
        The PNG's path; None when no run reports the quantity; a sentence (no PNG) when
        it is the same in every episode of every run.
    """
    plt = _pyplot()
    tasks = _tasks_of(runs)
    learners = palette.learners
    data: dict[tuple[str, str], dict[int, list[float]]] = {}
    for task in tasks:
        for learner in learners:
            rs = [r for r in runs if _task_label(r) == task and _learner(r) == learner]
            c = _curves(rs, quantity.getter)
            if c:
                data[task, learner] = c
    values = [v for c in data.values() for vs in c.values() for v in vs]
    if not values:
        return None
    if _constant(values):
        return f"{quantity.label}: {values[0]:.3g} in every training episode of every run"
    nrows, ncols = _grid(len(tasks))
    fig, axes = plt.subplots(nrows, ncols, figsize=(7.0 * ncols if ncols > 1 else 7.0,
                             2.55 * nrows + 1.0), squeeze=False, layout="constrained")  # fmt: skip
    spread = False
    for ax, task in zip(axes.flat, tasks, strict=False):
        here = [(n, data[task, n]) for n in learners if (task, n) in data]
        offsets = np.linspace(-0.12, 0.12, len(here)) if len(here) > 1 else [0.0]
        for (learner, c), dx in zip(here, offsets, strict=True):
            xs = np.array(list(c), dtype=float)
            med, lo, hi = np.array([_band(v) for v in c.values()]).T
            color = palette.color(learner)
            ax.plot(xs + dx, med, color=color, marker="o", ms=3.5, lw=1.6, label=learner)
            if any(len(v) > 1 for v in c.values()):
                spread = True
                if len(xs) > 1:
                    ax.fill_between(xs + dx, lo, hi, color=color, alpha=0.15, lw=0)
                else:
                    ax.errorbar(xs + dx, med, yerr=[med - lo, hi - med], color=color, lw=1.0,
                                capsize=2)  # fmt: skip
        _scale(ax, [v for _, c in here for vs in c.values() for v in vs], quantity.log)
        last = max(max(c) for _, c in here) if here else 1
        ax.set_xlim(0.5, last + 0.5)
        ax.set_xticks(range(1, last + 1, max(1, math.ceil(last / 10))))
        ax.set_title(task, fontsize=10, fontweight="bold")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
        ax.set_xlabel("training episode", fontsize=8)
        if not here:
            ax.text(0.5, 0.5, "no per-episode data", transform=ax.transAxes, ha="center",
                    color="0.45")  # fmt: skip
    for ax in axes.flat[len(tasks) :]:
        ax.set_visible(False)
    how = (
        "median over the runs (seeds x arms) still training; band: their range "
        "(interquartile range from 5 runs)"
        if spread
        else "one run per learner"
    )
    fig.suptitle(f"{quantity.label}\n{how}", fontsize=11)
    palette.legend(fig, arms="")
    return _save(fig, path)


# ---------------------------------------------------------------------------- LASA
def _plot_lasa(rows: list[dict[str, Any]], path: Path) -> Path:
    plt = _pyplot()
    shapes = list(dict.fromkeys(r["shape"] for r in rows))
    methods = sorted({r["method"] for r in rows}, key=lambda m: (m != "gpmds", m))
    palette = Palette(tuple(methods), ())
    by = {(r["shape"], r["method"]): r for r in rows}

    def get(r: dict[str, Any] | None, key: str, group: str | None) -> float:
        v = (r or {}).get(key)
        if group is not None:
            v = v.get(group) if isinstance(v, dict) else None
        n = _num(v)
        return np.nan if n is None else n

    panels = (
        ("success_rate", "all", "success rate, all 48 starts", (0.0, 1.05)),
        ("mean_reference_distance", "ood", "mean reference distance, OOD starts", None),
        ("dtw", None, "DTW to the demos (from their starts)", None),
    )
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(max(6.0, 0.45 * len(shapes) + 3.0), 7.5), sharex=True,
        layout="constrained",
    )  # fmt: skip
    x = np.arange(len(shapes))
    width = 0.8 / max(len(methods), 1)
    for ax, (key, group, title, ylim) in zip(axes, panels, strict=True):
        for j, m in enumerate(methods):
            vals = [get(by.get((s, m)), key, group) for s in shapes]
            ax.bar(x - 0.4 + width * (j + 0.5), vals, width, label=m, color=palette.color(m))
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("success rate")
    axes[1].set_ylabel("normalised units")
    axes[2].set_ylabel("normalised units")
    axes[0].legend(title="method", fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    many = len(shapes) > 6
    axes[-1].set_xticks(x, shapes, rotation=60 if many else 0, ha="right" if many else "center",
                        fontsize=8)  # fmt: skip
    fig.suptitle("LASA benchmark per shape (lower is better for the distances)", fontsize=10)
    return _save(fig, path)
