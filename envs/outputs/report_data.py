"""Reading benchmark results for the report: which JSON documents are runs or LASA results,
and the tolerant accessors of their optional fields."""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from envs.exceptions import NotFoundError
from envs.teaching.result import upgrade

__all__ = ["Report", "load_results"]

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
        NotFoundError: ``results_dir`` is not a folder (a ``FileNotFoundError``).
    """
    root = Path(results_dir)
    if not root.is_dir():
        raise NotFoundError(f"results folder {root} does not exist")
    report = Report()
    seen: dict[str, str] = {}

    def add_run(run: dict[str, Any], rel: str) -> None:
        # A suite writes each run twice (--out DIR and --json): count it once.
        key = json.dumps(
            {
                k: run.get(k)
                for k in ("task", "arm", "teacher", "learner", "learner_settings", "seed", "config")
            },
            sort_keys=True,
            default=str,
        )
        if key in seen:
            report.duplicates.append((rel, seen[key]))
            return
        seen[key] = rel
        report.runs.append({**upgrade(run), "_file": rel})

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


def _converged_of(run: dict[str, Any]) -> bool | None:
    """The run's ``converged`` flag (a version 1 document's ``success``), or None."""
    value = run.get("converged", run.get("success"))
    return value if isinstance(value, bool) else None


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


def _learner(run: dict[str, Any]) -> str:
    """The run's learner (``gpmds`` when it records none: the only one before)."""
    value = run.get("learner")
    return value if isinstance(value, str) and value else "gpmds"


def _groups(runs: Iterable[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Runs grouped by (task / teacher, arm): runs with different teachers never mix; with
    several learners the label is ``task / teacher / learner``, so learners never mix."""
    runs = list(runs)
    several = len({_learner(r) for r in runs}) > 1
    out: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        label = _task_label(r) + (f" / {_learner(r)}" if several else "")
        out[(label, str(r["arm"]))].append(r)
    return dict(sorted(out.items()))
