"""A static report of benchmark results: one markdown page with PNG plots.

:func:`make_report` reads every ``*.json`` under a results folder and recognises two kinds
of documents:

- LASA results (``lmds-bench lasa --json``): keys ``protocol``, ``settings``, ``results``
  (one dict per shape and method) and ``summary``;
- task runs (``lmds-bench run --json``): keys ``task``, ``arm``, ``seed``, ``success``,
  ``episodes_to_success`` and, optionally, ``config``, ``correction_time_s``,
  ``points_kept``, ``metrics``, ``evaluation_success_rate``, ``timings``, ``versions`` and a
  per-episode list ``episodes`` (``episode``, ``phase``, ``success``, ``corrections``,
  ``points_kept`` or ``points_total``, ``correction_time_s``, tracking-error statistics at
  the top level or in the episode's ``metrics``). A document holding such runs in a list
  (``runs`` or ``results``) counts as several runs.

Every optional key may be missing; the page says what it could not show. Other JSON files
are listed as skipped. The page (``report.md``) and its plots go to ``out_dir``:

- ``success.png``: success rate per task and arm (over seeds), and the mean evaluation
  success rate where runs report one;
- ``episodes_to_success.png``: episodes to success per task and arm, one dot per run
  (runs that never succeeded drawn at the top as crosses);
- ``learning_curves.png``: per training episode (mean over seeds), one column per task,
  one line per arm: tracking error, points kept (``points_total`` or ``points_kept``) and
  the teacher's correction time, each row drawn where the runs report it;
- ``lasa_success.png``: LASA per shape and method: success rate (all starts), mean
  reference distance (OOD starts) and DTW.

Plots are drawn off-screen (matplotlib's Agg backend); files are written through a
temporary name and a rename.
"""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Report", "load_results", "make_report"]

_ERROR_KEYS = (
    "tracking_error_mean",
    "mean_tracking_error",
    "tracking_error_median",
    "tracking_error",
    "tracking_error_p50",
)


@dataclass
class Report:
    """What :func:`load_results` found.

    Attributes:
        runs: task-run documents, each with ``_file`` (path relative to the results folder).
        lasa: LASA documents, each with ``_file``.
        skipped: (relative path, reason) of the JSON files not used.
        duplicates: (relative path, first file) of runs already read from another file
            (same task, arm, teacher, seed and config), counted once.
    """

    runs: list[dict[str, Any]] = field(default_factory=list)
    lasa: list[dict[str, Any]] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    duplicates: list[tuple[str, str]] = field(default_factory=list)


def _is_run(doc: Any) -> bool:
    return isinstance(doc, dict) and "task" in doc and "arm" in doc


def _is_lasa(doc: Any) -> bool:
    return (
        isinstance(doc, dict)
        and isinstance(doc.get("results"), list)
        and all(isinstance(r, dict) and "shape" in r and "method" in r for r in doc["results"])
        and bool(doc["results"])
    )


def load_results(results_dir: str | os.PathLike[str]) -> Report:
    """Read and classify every ``*.json`` under ``results_dir`` (recursively, sorted).

    Args:
        results_dir: the results folder.

    Returns:
        The runs, LASA documents and skipped files.

    Raises:
        FileNotFoundError: ``results_dir`` is not a folder.
    """
    root = Path(results_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"results folder {root} does not exist")
    report = Report()
    seen: dict[str, str] = {}

    def add_run(run: dict[str, Any], rel: str) -> None:
        # A suite writes each run twice (--out DIR and --json): count it once.
        key = json.dumps(
            {k: run.get(k) for k in ("task", "arm", "teacher", "seed", "config")},
            sort_keys=True,
            default=str,
        )
        if key in seen:
            report.duplicates.append((rel, seen[key]))
            return
        seen[key] = rel
        report.runs.append({**run, "_file": rel})

    for path in sorted(root.rglob("*.json")):
        rel = str(path.relative_to(root))
        try:
            doc = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            report.skipped.append((rel, f"unreadable: {exc}"))
            continue
        if _is_lasa(doc):
            report.lasa.append({**doc, "_file": rel})
        elif _is_run(doc):
            add_run(doc, rel)
        elif isinstance(doc, dict) and any(
            isinstance(doc.get(k), list) and any(_is_run(r) for r in doc[k])
            for k in ("runs", "results")
        ):
            key = "runs" if isinstance(doc.get("runs"), list) else "results"
            for r in doc[key]:
                if _is_run(r):
                    add_run(r, rel)
        else:
            report.skipped.append((rel, "neither a task run nor LASA results"))
    return report


# ---------------------------------------------------------------------------- values
def _num(value: Any) -> float | None:
    """A finite float, or None (bools count as 0/1)."""
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float)) and math.isfinite(float(value)):
        return float(value)
    return None


def _error_of(ep: dict[str, Any]) -> float | None:
    """The episode's tracking error: a mean if given, else a median; dicts (and the
    episode's ``metrics``) are looked into."""
    sources = [ep]
    if isinstance(ep.get("metrics"), dict):
        sources.append(ep["metrics"])
    for key, src in ((k, d) for k in _ERROR_KEYS for d in sources):
        value = src.get(key)
        if isinstance(value, dict):
            for sub in ("mean", "median", "p50"):
                if _num(value.get(sub)) is not None:
                    return _num(value.get(sub))
        elif _num(value) is not None:
            return _num(value)
    return None


def _points_of(ep: dict[str, Any]) -> float | None:
    """GP-MDS points after the episode (``points_total``, else ``points_kept``)."""
    for key in ("points_total", "points_kept"):
        if (v := _num(ep.get(key))) is not None:
            return v
    return None


def _success_of(run: dict[str, Any]) -> bool | None:
    value = run.get("success")
    if isinstance(value, bool):
        return value
    if isinstance(value, dict):  # e.g. {"value": true, ...}
        for key in ("value", "success", "all"):
            if isinstance(value.get(key), bool):
                return value[key]
    return None


def _seed_key(run: dict[str, Any]) -> tuple[int, str]:
    seed = run.get("seed")
    return (seed, "") if isinstance(seed, int) else (1 << 62, str(seed))


def _fmt(value: Any, spec: str = ".3g") -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return "–"
        return format(value, spec) if isinstance(value, float) else str(value)
    return str(value)


def _pct(value: Any) -> str:
    v = _num(value)
    return "–" if v is None else f"{v:.0%}"


def _task_label(run: dict[str, Any]) -> str:
    """The task name, with the teacher profile where the run names one."""
    teacher = run.get("teacher")
    return f"{run['task']} / {teacher}" if teacher else str(run["task"])


def _groups(runs: Iterable[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Runs grouped by (task / teacher, arm): runs with different teachers never mix."""
    out: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        out[(_task_label(r), str(r["arm"]))].append(r)
    return dict(sorted(out.items()))


# ---------------------------------------------------------------------------- plots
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
            ok = [s for s in (_success_of(r) for r in rs) if s is not None]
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
    labels = [f"{t}\n{a}" for t, a in groups]
    arms = sorted({a for _, a in groups})
    colors = _arm_colors(arms)
    values = []
    for rs in groups.values():
        values.extend(v for v in (_num(r.get("episodes_to_success")) for r in rs) if v is not None)
    top = (max(values) if values else 1.0) + 1.0
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(groups) + 2), 3.8))
    rng = np.random.default_rng(0)  # jitter only
    for i, ((_, arm), rs) in enumerate(groups.items()):
        ok = [v for v in (_num(r.get("episodes_to_success")) for r in rs) if v is not None]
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
    ax.set_xticks(range(len(labels)), labels, fontsize=8)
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


def _plot_learning_curves(runs: list[dict[str, Any]], path: Path) -> Path | None:
    plt = _pyplot()

    groups = _groups(runs)
    tasks = sorted({t for t, _ in groups})
    arms = sorted({a for _, a in groups})
    colors = _arm_colors(arms)
    all_getters = {
        "tracking error (mean per episode)": _error_of,
        "points kept (after the episode)": _points_of,
        "teacher's correction time [s]": lambda ep: _num(ep.get("correction_time_s")),
    }
    getters = {
        label: g
        for label, g in all_getters.items()
        if any(_curves(rs, g) is not None for rs in groups.values())
    }
    if not getters:
        return None
    rows = len(getters)
    fig, axes = plt.subplots(
        rows,
        len(tasks),
        figsize=(4.2 * len(tasks) + 0.5, 3.1 * rows),
        squeeze=False,
        sharex="col",
    )
    drawn = False
    for c, task in enumerate(tasks):
        for r_i, (label, getter) in enumerate(getters.items()):
            ax = axes[r_i, c]
            for arm in arms:
                curve = _curves(groups.get((task, arm), []), getter)
                if curve is None:
                    continue
                drawn = True
                ax.plot(*curve, "o-", color=colors[arm], label=arm, ms=3, lw=1.2)
            ax.set_title(f"{task}: {label}" if r_i == 0 else label, fontsize=9)
            ax.grid(alpha=0.3)
            if r_i == rows - 1:
                ax.set_xlabel("training episode")
                xs = [x for a in axes[:, c] for line in a.lines for x in line.get_xdata()]
                if xs:
                    lo, hi = int(min(xs)), int(max(xs))
                    ax.set_xlim(lo - 0.5, hi + 0.5)
                    step = max(1, (hi - lo) // 10 + 1)
                    ax.set_xticks(range(lo, hi + 1, step))
            if r_i == 0 and _positive_data(ax):
                ax.set_yscale("log")
            if ax.lines:
                ax.legend(fontsize=7, title="arm", title_fontsize=7)
    if not drawn:
        plt.close(fig)
        return None
    fig.suptitle("learning curves (mean over seeds)", fontsize=10)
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


# ---------------------------------------------------------------------------- markdown
def _runs_section(runs: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| task | arm | teacher | seed | success | episodes to success | eval. success | "
        "points kept | correction time [s] | file |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    order = sorted(
        runs, key=lambda r: (str(r["task"]), str(r["arm"]), str(r.get("teacher")), _seed_key(r))
    )
    for r in order:
        lines.append(
            f"| {r['task']} | {r['arm']} | {r.get('teacher', '–')} | {_fmt(r.get('seed'))} | "
            f"{_fmt(_success_of(r))} | "
            f"{_fmt(r.get('episodes_to_success'))} | {_pct(r.get('evaluation_success_rate'))} | "
            f"{_fmt(r.get('points_kept'))} | {_fmt(r.get('correction_time_s'))} | "
            f"`{r['_file']}` |"
        )
    lines += ["", "Per task, teacher and arm (over seeds):", ""]
    lines += [
        "| task / teacher | arm | runs | successful | episodes to success (median) | "
        "eval. success (mean) | points kept (mean) |",
        "|---|---|---|---|---|---|---|",
    ]
    for (task, arm), rs in _groups(runs).items():
        ok = [s for s in (_success_of(r) for r in rs) if s is not None]
        ets = [v for v in (_num(r.get("episodes_to_success")) for r in rs) if v is not None]
        ev = [v for v in (_num(r.get("evaluation_success_rate")) for r in rs) if v is not None]
        kept = [v for v in (_num(r.get("points_kept")) for r in rs) if v is not None]
        lines.append(
            f"| {task} | {arm} | {len(rs)} | "
            f"{f'{sum(ok)}/{len(ok)}' if ok else '–'} | "
            f"{_fmt(float(np.median(ets)) if ets else None, '.1f')} | "
            f"{_pct(np.mean(ev)) if ev else '–'} | "
            f"{_fmt(float(np.mean(kept)) if kept else None, '.0f')} |"
        )
    metrics = _metrics_table(runs)
    if metrics:
        lines += ["", "Task metrics (numbers in each run's `metrics`):", "", *metrics]
    return lines


def _flat_numbers(d: Any, prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    if not isinstance(d, dict):
        return out
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat_numbers(v, key + "."))
        elif (n := _num(v)) is not None:
            out[key] = n
    return out


def _metrics_table(runs: list[dict[str, Any]]) -> list[str]:
    """One table per task of the numbers in the runs' ``metrics`` (at most 16 columns)."""
    out: list[str] = []
    by_task: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        by_task[str(r["task"])].append(r)
    for task, rs in sorted(by_task.items()):
        flat = [(r, _flat_numbers(r.get("metrics"))) for r in rs]
        keys = sorted({k for _, f in flat for k in f})[:16]
        if not keys:
            continue
        out += [
            f"`{task}`:",
            "",
            "| arm | seed | " + " | ".join(keys) + " |",
            "|---|---|" + "---|" * len(keys),
        ]
        for r, f in sorted(flat, key=lambda rf: (str(rf[0]["arm"]), str(rf[0].get("seed")))):
            cells = " | ".join(_fmt(f.get(k)) for k in keys)
            out.append(f"| {r['arm']} | {_fmt(r.get('seed'))} | {cells} |")
        out.append("")
    return out


def _lasa_section(doc: dict[str, Any]) -> list[str]:
    lines = [f"File `{doc['_file']}`, protocol `{doc.get('protocol', '?')}`."]
    settings = doc.get("settings")
    if isinstance(settings, dict):
        lines.append("Settings: " + ", ".join(f"`{k}={v}`" for k, v in settings.items()) + ".")
    summary = doc.get("summary")
    if isinstance(summary, dict) and summary:
        lines += [
            "",
            "| method | shapes | success ID | OOD | all | MRD ID | MRD OOD | DTW | "
            "MSE held-out (median) | points kept (mean) | learn [ms] (mean) | query [µs] |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for m, s in summary.items():
            if not isinstance(s, dict):
                continue
            learn = _num(s.get("learn_s_mean"))
            lines.append(
                f"| {m} | {_fmt(s.get('shapes'), '.0f')} | {_pct(s.get('success_rate_id'))} | "
                f"{_pct(s.get('success_rate_ood'))} | {_pct(s.get('success_rate_all'))} | "
                f"{_fmt(s.get('mean_reference_distance_id'), '.4f')} | "
                f"{_fmt(s.get('mean_reference_distance_ood'), '.4f')} | "
                f"{_fmt(s.get('dtw'), '.4f')} | "
                f"{_fmt(s.get('velocity_mse_heldout_median'), '.4f')} | "
                f"{_fmt(s.get('points_kept_mean'), '.0f')} | "
                f"{_fmt(None if learn is None else learn * 1e3, '.0f')} | "
                f"{_fmt(s.get('query_us_mean'), '.1f')} |"
            )
    lines += [
        "",
        "| shape | method | success ID | OOD | all | MRD ID | MRD OOD | DTW | swept area | "
        "MSE held-out | points kept | learn [ms] | query [µs] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in doc["results"]:
        sr = r.get("success_rate") if isinstance(r.get("success_rate"), dict) else {}
        md = (
            r.get("mean_reference_distance")
            if isinstance(r.get("mean_reference_distance"), dict)
            else {}
        )
        learn = _num(r.get("learn_s"))
        lines.append(
            f"| {r['shape']} | {r['method']} | {_pct(sr.get('id'))} | {_pct(sr.get('ood'))} | "
            f"{_pct(sr.get('all'))} | {_fmt(md.get('id'), '.4f')} | {_fmt(md.get('ood'), '.4f')} | "
            f"{_fmt(r.get('dtw'), '.4f')} | {_fmt(r.get('swept_area'), '.4f')} | "
            f"{_fmt(r.get('velocity_mse_heldout'), '.4f')} | {_fmt(r.get('points_kept'))} | "
            f"{_fmt(None if learn is None else learn * 1e3, '.1f')} | "
            f"{_fmt(r.get('query_us'), '.1f')} |"
        )
    return lines


def _versions(docs: Iterable[dict[str, Any]]) -> list[str]:
    seen: dict[str, set[str]] = defaultdict(set)
    for d in docs:
        v = d.get("versions")
        if isinstance(v, dict):
            for k, val in v.items():
                seen[k].add(str(val))
    if not seen:
        return []
    return [", ".join(f"{k} {' / '.join(sorted(v))}" for k, v in sorted(seen.items()))]


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def make_report(
    results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None
) -> Path:
    """Turn the JSON results under ``results_dir`` into ``report.md`` with PNG plots.

    Args:
        results_dir: folder searched recursively for ``*.json`` result files.
        out_dir: where ``report.md`` and the PNGs go (created if needed); default
            ``<results_dir>/report``. When ``out_dir`` lies inside ``results_dir``, the
            JSON files under it are not read.

    Returns:
        The path of ``report.md``.

    Raises:
        FileNotFoundError: ``results_dir`` is not a folder.
    """
    root = Path(results_dir)
    out = root / "report" if out_dir is None else Path(out_dir)
    found = load_results(root)
    mine, base = out.resolve(), root.resolve()
    nested = mine != base and mine.is_relative_to(base)  # e.g. the default <results>/report

    def outside(rel: str) -> bool:
        return not (nested and (root / rel).resolve().is_relative_to(mine))

    found.runs = [d for d in found.runs if outside(d["_file"])]
    found.lasa = [d for d in found.lasa if outside(d["_file"])]
    found.skipped = [(f, why) for f, why in found.skipped if outside(f)]
    out.mkdir(parents=True, exist_ok=True)
    md: list[str] = ["# lmds-bench results", ""]
    md.append(
        f"From `{root}`: {len(found.runs)} task run(s), {len(found.lasa)} LASA result file(s)"
        + (f", {len(found.skipped)} file(s) skipped" if found.skipped else "")
        + (
            f"; {len(found.duplicates)} run(s) found twice counted once."
            if found.duplicates
            else "."
        )
    )
    md.append("")
    if found.runs:
        md += ["## Task runs", ""]
        p = _plot_success(found.runs, out / "success.png")
        md += [f"![success per task and arm]({p.name})", ""]
        p = _plot_episodes_to_success(found.runs, out / "episodes_to_success.png")
        md += [f"![episodes to success]({p.name})", ""]
        curves = _plot_learning_curves(found.runs, out / "learning_curves.png")
        if curves is not None:
            md += [f"![learning curves]({curves.name})", ""]
        else:
            md += ["_No per-episode data (`episodes`) in the runs: no learning curves._", ""]
        md += _runs_section(found.runs) + [""]
    else:
        md += ["_No task runs found._", ""]
    if found.lasa:
        md += ["## LASA benchmark", ""]
        for i, doc in enumerate(found.lasa):
            name = "lasa_success.png" if len(found.lasa) == 1 else f"lasa_success_{i}.png"
            p = _plot_lasa(doc["results"], out / name)
            md += [f"![LASA success per shape]({p.name})", ""]
            md += _lasa_section(doc) + [""]
    versions = _versions([*found.runs, *found.lasa])
    if versions:
        md += ["## Versions", "", *versions, ""]
    if found.skipped:
        md += ["## Skipped files", ""]
        md += [f"- `{f}`: {why}" for f, why in found.skipped]
        md.append("")
    path = out / "report.md"
    _write_text(path, "\n".join(md))
    return path
