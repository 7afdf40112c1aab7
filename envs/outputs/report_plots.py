"""The report's PNG plots (matplotlib, Agg backend), written through a temporary name."""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from envs.outputs.report_data import (
    _converged_of,
    _error_of,
    _groups,
    _num,
    _points_of,
)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    plt = _pyplot()
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)
    os.replace(tmp, path)
    return path


def _arm_colors(arms: Sequence[str]) -> dict[str, Any]:
    plt = _pyplot()
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return {a: cycle[i % len(cycle)] for i, a in enumerate(arms)}


_ARM_STYLES = (("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."))
"""(marker, line style) per arm, so that one arm's line never hides another's."""


def _arm_styles(arms: Sequence[str]) -> dict[str, tuple[str, str]]:
    return {a: _ARM_STYLES[i % len(_ARM_STYLES)] for i, a in enumerate(arms)}


def _plot_success(runs: list[dict[str, Any]], path: Path) -> Path:
    plt = _pyplot()
    groups = _groups(runs)
    tasks = sorted({t for t, _ in groups})
    arms = sorted({a for _, a in groups})
    colors = _arm_colors(arms)
    has_eval = any(_num(r.get("evaluation_success_rate")) is not None for r in runs)
    ncols = 2 if has_eval else 1
    fig, axes = plt.subplots(1, ncols, figsize=(max(5.0, 1.6 * len(tasks) + 2) * ncols, 3.8))
    axes = np.atleast_1d(axes)
    width = 0.8 / max(len(arms), 1)
    x = np.arange(len(tasks))
    for j, arm in enumerate(arms):
        rates, evals, counts = [], [], []
        for t in tasks:
            rs = groups.get((t, arm), [])
            ok = [s for s in (_converged_of(r) for r in rs) if s is not None]
            rates.append(np.mean(ok) if ok else np.nan)
            counts.append(len(ok))
            ev = [v for v in (_num(r.get("evaluation_success_rate")) for r in rs) if v is not None]
            evals.append(np.mean(ev) if ev else np.nan)
        pos = x - 0.4 + width * (j + 0.5)
        bars = axes[0].bar(pos, np.nan_to_num(rates), width, color=colors[arm], label=arm)
        for b, n, r in zip(bars, counts, rates, strict=True):
            cx = b.get_x() + b.get_width() / 2
            if n:
                axes[0].annotate(
                    f"{r:.0%}\n(n={n})", (cx, b.get_height()), ha="center", va="bottom", fontsize=7
                )
            else:
                axes[0].annotate("no runs", (cx, 0.01), ha="center", va="bottom", fontsize=7)
        if has_eval:
            axes[1].bar(pos, np.nan_to_num(evals), width, color=colors[arm], label=arm)
    titles = ["runs successful (over seeds)", "evaluation success rate (mean over seeds)"]
    for ax, title in zip(axes, titles, strict=False):
        ax.set_xticks(x, tasks, rotation=15, ha="right")
        ax.set_ylim(0, 1.18)
        ax.set_ylabel("success rate")
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[-1].legend(title="arm", fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, path)


def _plot_episodes_to_success(runs: list[dict[str, Any]], path: Path) -> Path:
    plt = _pyplot()
    groups = _groups(runs)
    labels = [f"{t}\n{a}" for t, a in groups]  # "task / teacher" over the arm
    arms = sorted({a for _, a in groups})
    colors = _arm_colors(arms)
    values = []
    for rs in groups.values():
        values.extend(
            v for v in (_num(r.get("episodes_to_convergence")) for r in rs) if v is not None
        )
    top = (max(values) if values else 1.0) + 1.0
    fig, ax = plt.subplots(figsize=(max(5.0, 1.0 * len(groups) + 2), 4.2))
    rng = np.random.default_rng(0)  # jitter only
    for i, ((_, arm), rs) in enumerate(groups.items()):
        ok = [v for v in (_num(r.get("episodes_to_convergence")) for r in rs) if v is not None]
        never = len(rs) - len(ok)
        jitter = rng.uniform(-0.12, 0.12, len(ok))
        ax.scatter(i + jitter, ok, color=colors[arm], s=28, zorder=3)
        if ok:
            ax.hlines(np.median(ok), i - 0.25, i + 0.25, color="black", lw=1.5, zorder=4)
        if never:
            ax.scatter(
                i + rng.uniform(-0.12, 0.12, never),
                np.full(never, top),
                marker="x",
                color="tab:red",
                s=30,
                zorder=3,
            )
    ax.axhline(top - 0.5, color="grey", lw=0.6, ls=":")
    ax.set_xticks(range(len(labels)), labels, fontsize=8, rotation=30, ha="right")
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.set_ylim(0, top + 0.8)
    ticks = [t for t in ax.get_yticks() if 0 <= t < top - 0.5 and float(t).is_integer()]
    ax.set_yticks([*ticks, top], [f"{t:.0f}" for t in ticks] + ["never"])
    ax.set_ylabel("episodes to success")
    ax.set_title(
        "episodes to success per run (line: median; red x at the top: never succeeded)",
        fontsize=10,
    )
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def _curves(rs: list[dict[str, Any]], getter: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """Episode index and the mean over runs of ``getter(episode)``, or None if no data."""
    by_ep: dict[int, list[float]] = defaultdict(list)
    for r in rs:
        eps = r.get("episodes")
        if not isinstance(eps, list):
            continue
        for i, ep in enumerate(eps):
            if not isinstance(ep, dict):
                continue
            v = getter(ep)
            if v is not None:
                idx = ep.get("episode", i)
                by_ep[int(idx) if isinstance(idx, (int, float)) else i].append(v)
    if not by_ep:
        return None
    xs = np.array(sorted(by_ep))
    return xs, np.array([np.mean(by_ep[x]) for x in xs])


def _constant(values: Sequence[float]) -> bool:
    return len(values) > 0 and max(values) - min(values) <= 1e-12 * max(1.0, abs(max(values)))


def _plot_learning_curves(runs: list[dict[str, Any]], path: Path) -> Path | None:
    """One column per task / teacher, one row per quantity (each with its unit).

    A row whose curves are constant everywhere (e.g. no correction in any run) is left
    out and named in the figure's note; a single constant panel says its value in text.
    """
    plt = _pyplot()

    groups = _groups(runs)
    tasks = sorted({t for t, _ in groups})
    arms = sorted({a for _, a in groups})
    colors = _arm_colors(arms)
    styles = _arm_styles(arms)
    all_getters = {
        "tracking error, relative |v - v_cmd| / |v_cmd| (episode mean)": _error_of,
        "points kept after the episode": _points_of,
        "teacher's correction time [s]": lambda ep: _num(ep.get("correction_time_s")),
    }
    curves: dict[tuple[str, str, str], tuple[np.ndarray, np.ndarray]] = {}
    for label, g in all_getters.items():
        for task in tasks:
            for arm in arms:
                c = _curves(groups.get((task, arm), []), g)
                if c is not None:
                    curves[label, task, arm] = c
    getters, dropped = [], []
    for label in all_getters:
        ys = [float(y) for (lab, _, _), (_, yv) in curves.items() if lab == label for y in yv]
        if not ys:
            continue
        if _constant(ys):
            dropped.append(f"{label.split(' [')[0]}: {ys[0]:.3g} in every episode")
        else:
            getters.append(label)
    if not getters:
        return None
    rows = len(getters)
    fig, axes = plt.subplots(
        rows,
        len(tasks),
        figsize=(4.4 * len(tasks) + 0.5, 3.0 * rows + 0.6),
        squeeze=False,
        sharex="col",
        layout="constrained",
    )
    for c, task in enumerate(tasks):
        for r_i, label in enumerate(getters):
            ax = axes[r_i, c]
            here = {a: curves[label, task, a] for a in arms if (label, task, a) in curves}
            ys = [float(y) for _, yv in here.values() for y in yv]
            if ys and _constant(ys):  # say the value; a flat line tells nothing more
                ax.text(0.5, 0.5, f"constant: {ys[0]:.3g}\n({', '.join(here)})",
                        transform=ax.transAxes, ha="center", va="center", fontsize=9,
                        color="0.3")  # fmt: skip
                ax.set_yticks([])
                here = {}
            for k, (arm, curve) in enumerate(here.items()):
                marker, ls = styles[arm]
                x = curve[0] + (k - (len(here) - 1) / 2) * 0.06  # side by side, not on top
                ax.plot(x, curve[1], marker=marker, ls=ls, color=colors[arm], label=arm, ms=4,
                        lw=1.3, alpha=0.9)  # fmt: skip
            if r_i == 0:
                ax.set_title(task, fontsize=10, fontweight="bold")
            if c == 0:
                ax.set_ylabel(label.replace(", ", ",\n", 1), fontsize=8)
            ax.grid(alpha=0.3)
            if r_i == rows - 1:
                ax.set_xlabel("training episode")
                xs = [x for a in axes[:, c] for line in a.lines for x in line.get_xdata()]
                xs = xs or [float(x) for (_, t, _), (xv, _) in curves.items() if t == task
                            for x in xv]  # fmt: skip
                if xs:
                    lo, hi = round(min(xs)), round(max(xs))
                    ax.set_xlim(lo - 0.5, hi + 0.5)
                    step = max(1, (hi - lo) // 10 + 1)
                    ax.set_xticks(range(lo, hi + 1, step))
            if r_i == 0 and _positive_data(ax):
                ax.set_yscale("log")
            if ax.lines and r_i == 0:
                ax.legend(fontsize=7, title="arm", title_fontsize=7)
    title = "learning curves (mean over seeds)"
    if dropped:
        title += "\nnot drawn, constant: " + "; ".join(dropped)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _positive_data(ax: Any) -> bool:
    ys = [y for line in ax.lines for y in line.get_ydata()]
    return bool(ys) and min(ys) > 0 and max(ys) / min(ys) > 20


def _plot_lasa(rows: list[dict[str, Any]], path: Path) -> Path:
    plt = _pyplot()
    shapes = list(dict.fromkeys(r["shape"] for r in rows))
    methods = sorted({r["method"] for r in rows}, key=lambda m: (m != "gpmds", m))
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
        len(panels), 1, figsize=(max(6.0, 0.45 * len(shapes) + 3.0), 7.5), sharex=True
    )
    x = np.arange(len(shapes))
    width = 0.8 / max(len(methods), 1)
    for ax, (key, group, title, ylim) in zip(axes, panels, strict=True):
        for j, m in enumerate(methods):
            vals = [get(by.get((s, m)), key, group) for s in shapes]
            ax.bar(x - 0.4 + width * (j + 0.5), vals, width, label=m)
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("success rate")
    axes[1].set_ylabel("normalised units")
    axes[2].set_ylabel("normalised units")
    axes[0].legend(title="method", fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1].set_xticks(x, shapes, rotation=60, ha="right", fontsize=8)
    fig.suptitle("LASA benchmark per shape (lower is better for the distances)", fontsize=10)
    return _save(fig, path)
