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
  reference distance (OOD starts) and DTW;
- with runs of several learners (``learner`` in the run), a "Learners compared" section:
  per task a table and ``learners_<task>.png`` (:mod:`envs.outputs.report_learners`),
  and the LASA section starts with one row per learner over the LASA files.

Plots are drawn off-screen (matplotlib's Agg backend); files are written through a
temporary name and a rename.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from envs.outputs.report_data import (
    Report,
    _converged_of,
    _fmt,
    _groups,
    _learner,
    _num,
    _pct,
    _seed_key,
    load_results,
)
from envs.outputs.report_learners import comparison_section, lasa_learner_rows
from envs.outputs.report_plots import (
    _plot_episodes_to_success,
    _plot_lasa,
    _plot_learning_curves,
    _plot_success,
)

__all__ = ["Report", "load_results", "make_report"]


# ---------------------------------------------------------------------------- markdown
def _runs_section(runs: list[dict[str, Any]]) -> list[str]:
    several = len({_learner(r) for r in runs}) > 1  # a learner column only then
    lines = [
        "| task | arm | teacher | " + ("learner | " if several else "") + "seed | success | "
        "episodes to success | eval. success | points kept | correction time [s] | file |",
        "|---|---|---|" + ("---|" if several else "") + "---|---|---|---|---|---|---|",
    ]
    order = sorted(
        runs,
        key=lambda r: (
            str(r["task"]),
            str(r["arm"]),
            str(r.get("teacher")),
            _learner(r),
            _seed_key(r),
        ),
    )
    for r in order:
        lines.append(
            f"| {r['task']} | {r['arm']} | {r.get('teacher', '–')} | "
            + (f"{_learner(r)} | " if several else "")
            + f"{_fmt(r.get('seed'))} | "
            f"{_fmt(_converged_of(r))} | "
            f"{_fmt(r.get('episodes_to_convergence'))} | "
            f"{_pct(r.get('evaluation_success_rate'))} | "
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
        ok = [s for s in (_converged_of(r) for r in rs) if s is not None]
        ets = [v for v in (_num(r.get("episodes_to_convergence")) for r in rs) if v is not None]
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
        lines += [
            "`eval_*_mean` / `eval_*_max`: mean and largest over the held-out evaluation "
            "episodes; `first_episode_success`: 1 when the first training episode ended in "
            "success, with or without the teacher's help (not the number of episodes "
            "needed: that is `episodes to success`); `train_interventions`, "
            "`correction_pairs`: the teacher's corrections over all training episodes and "
            "the (x, xdot) pairs they recorded.",
        ]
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
            "| arm | teacher | seed | " + " | ".join(keys) + " |",
            "|---|---|---|" + "---|" * len(keys),
        ]
        order = sorted(
            flat,
            key=lambda rf: (str(rf[0]["arm"]), str(rf[0].get("teacher")), _seed_key(rf[0])),
        )
        for r, f in order:
            cells = " | ".join(_fmt(f.get(k)) for k in keys)
            out.append(
                f"| {r['arm']} | {r.get('teacher', '?')} | {_fmt(r.get('seed'))} | {cells} |"
            )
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


def _drift(docs: Iterable[dict[str, Any]]) -> list[str]:
    """One warning per distinct version set that is not the lock's (envs.provenance)."""
    from envs.provenance import drift_warning

    out: list[str] = []
    for d in docs:
        v = d.get("versions")
        if isinstance(v, dict):
            w = drift_warning({str(k): str(x) for k, x in v.items()})
            if w and w not in out:
                out.append(w)
    return out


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
        envs.exceptions.NotFoundError: ``results_dir`` is not a folder (a
            ``FileNotFoundError``).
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
    for w in _drift([*found.runs, *found.lasa]):  # said first, and again under Versions
        md += [f"> **Warning.** {w}", ""]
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
        md += comparison_section(found.runs, out)
    else:
        md += ["_No task runs found._", ""]
    if found.lasa:
        md += ["## LASA benchmark", ""]
        compared = lasa_learner_rows(found.lasa)
        if compared:
            md += ["One row per learner (the first file that holds it):", "", *compared, ""]
        for i, doc in enumerate(found.lasa):
            name = "lasa_success.png" if len(found.lasa) == 1 else f"lasa_success_{i}.png"
            p = _plot_lasa(doc["results"], out / name)
            md += [f"![LASA success per shape]({p.name})", ""]
            md += _lasa_section(doc) + [""]
    versions = _versions([*found.runs, *found.lasa])
    drift = _drift([*found.runs, *found.lasa])
    if versions or drift:
        md += ["## Versions", "", *versions, ""]
        md += [f"> **Warning.** {w}" for w in drift] + ([""] if drift else [])
    if found.skipped:
        md += ["## Skipped files", ""]
        md += [f"- `{f}`: {why}" for f, why in found.skipped]
        md.append("")
    path = out / "report.md"
    _write_text(path, "\n".join(md))
    return path
