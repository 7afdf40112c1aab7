"""The report's sessions and effort-curve parts (docs/sessions.md).

- :func:`sessions_section`: for runs of session tasks, ``retention.png``: one small heat map
  per task (with its variant) and learner, the mean retention matrix over the runs
  (seeds, arms) with each value printed in its cell, and a table of the backward
  transfer (mean, min, max over the runs).
- :func:`effort_section`: for runs with an effort curve, ``effort_curves.png``: per task
  one axis of held-out success against cumulative teacher time and one against points
  kept, one line per learner (the mean over its runs of the step curves), and a table of
  the area under the curve (:func:`envs.teaching.retention.effort_auc`).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from envs.outputs.report_data import _learner
from envs.outputs.report_plots import Palette, _pyplot, _save

__all__ = ["effort_section", "effort_series", "mean_matrix", "sessions_section", "step_mean"]

_OFFSET = 0.012  # the vertical offset between two learners' effort curves


def _task_key(run: dict[str, Any]) -> str:
    variant = (run.get("sessions") or {}).get("variant")
    return f"{run['task']} ({variant})" if variant else str(run["task"])


def mean_matrix(matrices: list[list[list[float | None]]]) -> list[list[float | None]]:
    """The entrywise mean of retention matrices of one size (None stays None)."""
    K = len(matrices[0])
    return [
        [
            None if matrices[0][i][j] is None else float(np.mean([m[i][j] for m in matrices]))  # type: ignore[arg-type]
            for j in range(K)
        ]
        for i in range(K)
    ]


def step_mean(curves: list[list[tuple[float, float]]], grid: np.ndarray) -> np.ndarray:
    """The mean over curves of step functions (each a list of (x, y), x non-decreasing;
    y holds from its x to the next; 0 before the first) evaluated at ``grid`` (G,)."""
    out = np.zeros((len(curves), len(grid)))
    for k, curve in enumerate(curves):
        xs = np.array([p[0] for p in curve])
        ys = np.array([p[1] for p in curve])
        idx = np.searchsorted(xs, grid, side="right") - 1
        out[k] = np.where(idx >= 0, ys[np.clip(idx, 0, None)], 0.0)
    return out.mean(axis=0)


def sessions_section(runs: list[dict[str, Any]], out: Path, palette: Palette) -> list[str]:
    """The "Sessions" section (markdown lines) and ``retention.png``; [] without session runs."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        s = r.get("sessions")
        if isinstance(s, dict) and s.get("retention"):
            groups[(_task_key(r), _learner(r))].append(r)
    if not groups:
        return []
    tasks = sorted({t for t, _ in groups})
    learners = [n for n in palette.learners if any((t, n) in groups for t in tasks)]
    plt = _pyplot()
    fig, axes = plt.subplots(
        len(tasks), len(learners), figsize=(2.4 * len(learners) + 0.6, 2.3 * len(tasks)),
        squeeze=False, layout="constrained",
    )  # fmt: skip
    rows = []
    for ti, task in enumerate(tasks):
        for li, learner in enumerate(learners):
            ax = axes[ti][li]
            rs = groups.get((task, learner), [])
            if not rs:
                ax.set_axis_off()
                continue
            M = mean_matrix([r["sessions"]["retention"] for r in rs])
            K = len(M)
            A = np.array([[np.nan if v is None else v for v in row] for row in M])
            ax.imshow(A, vmin=0.0, vmax=1.0, cmap="viridis")
            for i in range(K):
                for j in range(i + 1):
                    v = A[i, j]
                    ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8,
                            color="black" if v > 0.6 else "white")  # fmt: skip
            ax.set_xticks(range(K), [f"j={j + 1}" for j in range(K)], fontsize=7)
            ax.set_yticks(range(K), [f"i={i + 1}" for i in range(K)], fontsize=7)
            ax.set_title(f"{task}\n{learner} ({len(rs)} run{'s' if len(rs) != 1 else ''})",
                         fontsize=7)  # fmt: skip
            bwts = [r["sessions"]["backward_transfer"] for r in rs]
            bwts = [b for b in bwts if b is not None]
            rows.append((task, learner, len(rs), bwts))
    p = _save(fig, out / "retention.png")
    md = [
        "### Sessions: retention and backward transfer",
        "",
        "R[i][j]: held-out success on session j's starts after session i (mean over the "
        "runs); backward transfer = -NBT, the mean change of R on earlier sessions "
        "(0: nothing lost; docs/sessions.md).",
        "",
        f"![retention matrices per task and learner]({p.name})",
        "",
        "| task | learner | runs | backward transfer: mean | min | max |",
        "|---|---|---|---|---|---|",
    ]
    return md + _summary_rows(rows, "+.3f")


def effort_section(runs: list[dict[str, Any]], out: Path, palette: Palette) -> list[str]:
    """The "Effort curves" section and ``effort_curves.png``; [] without curves."""
    groups: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        c = r.get("effort_curve")
        if isinstance(c, dict) and c.get("points"):
            groups[_task_key(r)][_learner(r)].append(c)
    if not groups:
        return []
    tasks = sorted(groups)
    plt = _pyplot()
    fig, axes = plt.subplots(
        2, len(tasks), figsize=(3.6 * len(tasks) + 0.4, 5.2), squeeze=False, layout="constrained"
    )
    rows = []
    axes_keys = (
        (0, "teacher_time_s", "cumulative teacher time [s]"),
        (1, "points_kept", "points kept"),
    )
    for ti, task in enumerate(tasks):
        learners = [n for n in palette.learners if n in groups[task]]
        for row, key, label in axes_keys:
            grid, series = effort_series(groups[task], learners, key)
            ax = axes[row][ti]
            for n in learners:
                ax.step(grid, series[n], where="post", color=palette.color(n), label=n, lw=1.4)
            ax.set_xlabel(label, fontsize=8)
            ax.set_ylim(-0.06, 1.06)
            ax.set_ylabel("held-out success", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0][ti].set_title(task, fontsize=8)
        for n in learners:
            cs = groups[task][n]
            aucs = [c["auc"] for c in cs if c.get("auc") is not None]
            rows.append((task, n, len(cs), aucs))
    axes[0][0].legend(fontsize=7, frameon=False)
    p = _save(fig, out / "effort_curves.png")
    md = [
        "### Curves of teaching effort",
        "",
        "Held-out success (the first `effort_curve_starts` held-out starts) after each "
        "training episode, against the teacher time and the points kept so far (mean of "
        f"the runs' step curves, each learner's drawn {_OFFSET:g} above the previous one's "
        "so that equal curves stay apart; after its last training episode a curve holds "
        "its value); AUC: the area under success against teacher time over "
        "the horizon max_episodes x teacher.budget, divided by it (docs/sessions.md).",
        "",
        f"![effort curves per task]({p.name})",
        "",
        "| task | learner | runs | AUC: mean | min | max |",
        "|---|---|---|---|---|---|",
    ]
    return md + _summary_rows(rows, ".3f")


def effort_series(
    curves_of: dict[str, list[dict[str, Any]]], learners: list[str], key: str
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One axis of ``effort_curves.png``: the grid (G,) and each learner's drawn curve (G,).

    Args:
        curves_of: per learner, its runs' ``effort_curve`` blocks.
        learners: the learners in drawing order.
        key: the x of the axis, ``"teacher_time_s"`` [s] or ``"points_kept"``.

    The grid spans the axis to 1.05 x the largest x of any learner, so that a learner
    whose training ended early holds its last success to the axis' end (the AUC's
    reading: no more teaching, no change); learner i's curve is the mean of its runs'
    step curves shifted by ``_OFFSET * (i - (L - 1) / 2)``, so that equal curves stay
    apart.
    """
    curves = {
        n: [[(float(p[key]), float(p["success_rate"])) for p in c["points"]] for c in curves_of[n]]
        for n in learners
    }
    top = max(x for cs in curves.values() for cv in cs for x, _ in cv)
    grid = np.linspace(0.0, max(top, 1e-9) * 1.05, 400)
    mid = (len(learners) - 1) / 2
    return grid, {
        n: step_mean(curves[n], grid) + _OFFSET * (i - mid) for i, n in enumerate(learners)
    }


def _summary_rows(rows: list[tuple[str, str, int, list[float]]], fmt: str) -> list[str]:
    """Table rows ``| task | learner | runs | mean | min | max |`` of per-run values
    (``-`` without any), each number in the format ``fmt``; then a blank line."""
    out = []
    for task, learner, n, v in rows:
        cells = [format(x, fmt) for x in (float(np.mean(v)), min(v), max(v))] if v else ["-"] * 3
        out.append(f"| {task} | {learner} | {n} | " + " | ".join(cells) + " |")
    return out + [""]
