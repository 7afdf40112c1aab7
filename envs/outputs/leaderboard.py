"""Ranking learners over result stores: strata, per-learner scores and the comparison.

A **stratum** is one task condition: task x arm x teacher (and, when the runs of one
task, arm and teacher differ in their resolved config, as a sweep's grid makes them,
the config values that differ). The arm changes the kinematics, the controller's limits
and so the difficulty; the teacher changes what a learner is given to learn from; runs
of different arms or teachers are not draws from one distribution, so the bootstrap
resamples runs (seeds) only within a stratum, and every stratum weighs the same in the
means. A learner is its ``learner`` name (``gpmds`` when a run records none), with the
settings that tell its variants apart when a store holds several (``name{k=v}``).

Per run two scores: ``solved`` (recorded by the loop, :data:`envs.teaching.loop.
SOLVED_EVALUATION_RATE`: converged and at least 80 % of the held-out evaluation passed;
the same field the report and the summary read) and ``evaluation_success_rate`` (the
fraction of held-out evaluation episodes that succeeded). :func:`compare` gives, per
learner, the solved rate and the evaluation success (means over its strata), the IQM of
evaluation success over its runs (tasks x seeds) and the probability of improvement over
a baseline, each with a 95 % stratified-bootstrap interval (:mod:`envs.outputs.stats`),
and the same per stratum. Runs stored as ``error`` or ``timeout`` are counted as failed
and left out of the scores.
"""

from __future__ import annotations

import json
import os
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from dataclasses import field as _field
from pathlib import Path
from typing import Any

import numpy as np

from envs.exceptions import ConfigError
from envs.outputs import robustness, stats

__all__ = [
    "DEFAULT_BASELINE",
    "FORMAT",
    "FORMAT_VERSION",
    "Stratum",
    "check_runs",
    "compare",
    "load_stores",
    "select",
]

FORMAT = "lmds-bench-compare"
"""The ``format`` of the comparison document."""
FORMAT_VERSION = 1
"""Its ``format_version``: raised when a field changes meaning or goes."""
DEFAULT_BASELINE = "gpmds"
"""The learner the others are compared with unless told otherwise."""


@dataclass(frozen=True, order=True)
class Stratum:
    """One task condition the runs are grouped (and resampled) in.

    Attributes:
        task, arm, teacher: the run's.
        variant: the config values that set it apart from the other runs of the same
            task, arm and teacher (``"key=value,..."``), ``""`` when they all agree.
    """

    task: str
    arm: str
    teacher: str
    variant: str = ""

    @property
    def label(self) -> str:
        """``task / arm / teacher[ / variant]``."""
        parts = [self.task, self.arm, self.teacher] + ([self.variant] if self.variant else [])
        return " / ".join(parts)

    def to_dict(self) -> dict[str, str]:
        return {
            "task": self.task,
            "arm": self.arm,
            "teacher": self.teacher,
            "variant": self.variant,
            "label": self.label,
        }


# ---------------------------------------------------------------------------- reading
def _ok(run: dict[str, Any]) -> bool:
    return run.get("run_status", "ok") == "ok"


def _name(run: dict[str, Any]) -> str:
    value = run.get("learner")
    return value if isinstance(value, str) and value else DEFAULT_BASELINE


def _identity(run: dict[str, Any]) -> str:
    keys = ("task", "arm", "teacher", "learner", "learner_settings", "seed", "config")
    keys += ("perturbation",)  # a pushed run and the clean one of a seed are two runs
    return json.dumps({k: run.get(k) for k in keys}, sort_keys=True, default=str)


def load_stores(paths: Sequence[str | os.PathLike[str]]) -> tuple[list[dict], list[dict]]:
    """Read the run records of several stores (folders of result JSONs).

    Args:
        paths: the stores (``lmds-bench suite/sweep --out`` folders, or any folder of
            ``lmds-bench run --json`` results), read recursively.

    Returns:
        ``(runs, stores)``: the run records (each with ``_file`` and ``_store``; a run
        found in several stores counted once, from the first) and per store ``path``,
        ``runs`` (ok records), ``failed`` (error / timeout records), ``skipped`` (JSON
        files that are no run) and ``duplicates`` (runs already read).

    Raises:
        ConfigError: a path is not a folder, or holds no run record.
    """
    from envs.outputs.report_data import load_results

    runs: list[dict[str, Any]] = []
    infos: list[dict[str, Any]] = []
    seen: set[str] = set()
    if not paths:
        raise ConfigError("no store given: name at least one folder of result JSONs")
    for p in paths:
        root = Path(p)
        if not root.is_dir():
            what = "does not exist" if not root.exists() else "is a file, not a folder"
            raise ConfigError(
                f"store {str(p)!r} {what}; a store is the folder of result JSONs that "
                "`lmds-bench suite/sweep --out` writes"
            )
        found = load_results(root)
        if not found.runs:
            n = len(found.skipped) + len(found.lasa)
            raise ConfigError(
                f"store {str(p)!r} holds no run record ({n} JSON file(s), none a task run "
                "written by `lmds-bench run/suite/sweep`)"
            )
        info = {"path": str(p), "runs": 0, "failed": 0, "skipped": len(found.skipped)}
        info["duplicates"] = 0
        for r in [*found.runs, *_shadowed(root, found)]:
            key = _identity(r) + _version(r)  # another version's run is another run
            if key in seen:
                info["duplicates"] += 1
                continue
            seen.add(key)
            info["runs" if _ok(r) else "failed"] += 1
            runs.append({**r, "_store": str(p)})
        infos.append(info)
    return runs, infos


def _shadowed(root: Path, found: Any) -> list[dict[str, Any]]:
    """The runs :func:`~envs.outputs.report_data.load_results` counted once because an
    earlier file holds the same task, arm, teacher, learner, seed and config: returned
    when they come from another lmds-bench version (so :func:`check_runs` sees them)."""
    kept: dict[str, set[str]] = defaultdict(set)
    for r in found.runs:
        kept[r["_file"]].add(_version(r))
    out = []
    for rel, first in found.duplicates:
        try:
            doc = json.loads((root / rel).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        docs = [doc] if "task" in doc else doc.get("runs") or doc.get("results") or []
        for d in docs:
            if isinstance(d, dict) and "task" in d and _version(d) not in kept[first]:
                out.append({**d, "_file": rel})
    return out


def _where(run: dict[str, Any]) -> str:
    return os.path.join(str(run.get("_store", "")), str(run.get("_file", "?")))


def _version(run: dict[str, Any]) -> str:
    v = run.get("versions")
    value = v.get("lmds-bench") if isinstance(v, dict) else None
    return str(value) if value else "unknown"


def check_runs(runs: Iterable[dict[str, Any]]) -> None:
    """Raise ConfigError unless the runs can be ranked together.

    Every record needs ``task``, ``arm``, ``teacher`` and ``seed``; every ok record a
    boolean ``solved`` (recorded since the loop says converged and solved) and an
    ``evaluation_success_rate`` in [0, 1]; and all records the same lmds-bench version
    (``versions["lmds-bench"]``: it is part of the run key, and what a seed gives may
    change with it).
    """
    by_version: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        for key in ("task", "arm", "teacher"):
            if not isinstance(r.get(key), str):
                raise ConfigError(f"{_where(r)}: a run record without a {key!r} name")
        if not isinstance(r.get("seed"), int):
            raise ConfigError(f"{_where(r)}: a run record without an integer 'seed'")
        if _ok(r):
            if not isinstance(r.get("solved"), bool):
                raise ConfigError(
                    f"{_where(r)}: the run records no 'solved' flag (written by an older "
                    "lmds-bench, before runs said converged and solved); rerun it"
                )
            rate = r.get("evaluation_success_rate")
            if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0 <= rate <= 1:
                raise ConfigError(
                    f"{_where(r)}: 'evaluation_success_rate' must be a number in [0, 1], "
                    f"got {rate!r}"
                )
        by_version[_version(r)].append(r)
    if len(by_version) > 1:
        parts = [
            f"{v} ({len(rs)} run(s), e.g. {_where(rs[0])})" for v, rs in sorted(by_version.items())
        ]
        raise ConfigError(
            "the stores mix results of lmds-bench versions "
            + ", ".join(parts)
            + "; runs of different versions are not comparable (the version is part of "
            "the run key): compare each version's stores separately, or rerun the older runs"
        )


def select(
    runs: list[dict[str, Any]],
    tasks: Sequence[str] | None = None,
    arms: Sequence[str] | None = None,
    teachers: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
) -> list[dict[str, Any]]:
    """The runs of the given tasks, arms, teachers and seeds (None: all).

    Raises:
        UnknownNameError: a name or seed that no run has (the message lists those present).
    """
    from envs.exceptions import UnknownNameError

    out = runs
    for field, wanted in (("task", tasks), ("arm", arms), ("teacher", teachers)):
        if wanted is None:
            continue
        present = sorted({str(r.get(field)) for r in runs})
        for name in wanted:
            if name not in present:
                raise UnknownNameError(
                    f"no run of {field} {name!r} in the stores; they hold: {', '.join(present)}"
                )
        out = [r for r in out if r.get(field) in wanted]
    if seeds is not None:
        present_seeds = sorted({int(r["seed"]) for r in runs if r.get("seed") is not None})
        missing = sorted(set(seeds) - set(present_seeds))
        if missing:
            raise UnknownNameError(
                f"no run of seed {', '.join(map(str, missing))} in the stores; "
                f"they hold seeds: {', '.join(map(str, present_seeds))}"
            )
        out = [r for r in out if r.get("seed") in set(seeds)]
    return out


# ---------------------------------------------------------------------------- grouping
def _compact(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def _varying(dicts: list[Any]) -> list[str]:
    """The keys whose values are not the same in every dict."""
    ds = [d if isinstance(d, dict) else {} for d in dicts]
    keys = sorted({k for d in ds for k in d})
    return [k for k in keys if len({_compact(d.get(k)) for d in ds}) > 1]


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    """A nested config as ``{"a.b": value}`` (so a variant names only the leaves that differ)."""
    out: dict[str, Any] = {}
    for k, v in (d if isinstance(d, dict) else {}).items():
        if isinstance(v, dict) and v:
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def strata_of(runs: list[dict[str, Any]]) -> list[Stratum]:
    """The stratum of each run (same order)."""
    groups: dict[tuple[str, str, str], list[int]] = defaultdict(list)
    for i, r in enumerate(runs):
        groups[(str(r["task"]), str(r["arm"]), str(r["teacher"]))].append(i)
    out: list[Stratum] = [Stratum("", "", "")] * len(runs)
    for (task, arm, teacher), idx in groups.items():
        configs = {i: _flat(runs[i].get("config")) for i in idx}
        for i in idx:  # runs under another perturbation are another condition
            configs[i]["perturb"] = robustness.label_of(runs[i])
        keys = _varying(list(configs.values()))
        for i in idx:
            variant = ",".join(f"{k}={_compact(configs[i].get(k))}" for k in keys)
            out[i] = Stratum(task, arm, teacher, variant)
    return out


def labels_of(runs: list[dict[str, Any]], strata: list[Stratum]) -> list[str]:
    """The learner label of each run: its name, with the settings that differ between
    the ok runs of that name within one stratum (``name{k=v,...}``) when there are any."""
    within: dict[tuple[str, Stratum], list[Any]] = defaultdict(list)
    for r, s in zip(runs, strata, strict=True):
        if _ok(r):
            within[(_name(r), s)].append(r.get("learner_settings"))
    keys: dict[str, set[str]] = defaultdict(set)
    for (name, _), settings in within.items():
        keys[name].update(_varying(settings))
    out = []
    for r in runs:
        name, ks = _name(r), sorted(keys[_name(r)])
        settings = r.get("learner_settings") if isinstance(r.get("learner_settings"), dict) else {}
        out.append(
            name
            + ("{" + ",".join(f"{k}={_compact(settings.get(k))}" for k in ks) + "}" if ks else "")
        )
    return out


@dataclass
class _Cell:
    """The runs of one learner in one stratum."""

    solved: list[float]
    evaluation: list[float]
    seeds: list[int]
    failed: int = 0
    perturbed: dict[tuple[str, float], list[float]] = _field(default_factory=dict)


def _table(runs: list[dict[str, Any]]) -> dict[Stratum, dict[str, _Cell]]:
    strata = strata_of(runs)
    labels = labels_of(runs, strata)
    table: dict[Stratum, dict[str, _Cell]] = defaultdict(dict)
    order = sorted(range(len(runs)), key=lambda i: (strata[i], labels[i], runs[i]["seed"]))
    for i in order:
        r = runs[i]
        cell = table[strata[i]].setdefault(labels[i], _Cell([], [], []))
        if _ok(r):
            cell.solved.append(float(r["solved"]))
            cell.evaluation.append(float(r["evaluation_success_rate"]))
            cell.seeds.append(int(r["seed"]))
            for key, score in robustness.run_scores(r).items():
                cell.perturbed.setdefault(key, []).append(score)
        else:
            cell.failed += 1
    return dict(sorted(table.items()))


# ---------------------------------------------------------------------------- compare
def _rank(rows: list[dict[str, Any]]) -> None:
    """Sort rows best first (IQM, then mean evaluation success, then solved rate) and
    number them; rows equal in all three share a rank."""

    def key(row: dict[str, Any]) -> tuple[float, ...]:
        return tuple(-row[k]["value"] for k in ("iqm", "evaluation_success", "solved_rate"))

    rows.sort(key=lambda row: (key(row), row["learner"]))
    for i, row in enumerate(rows):
        row["rank"] = rows[i - 1]["rank"] if i and key(rows[i - 1]) == key(row) else i + 1


def compare(
    runs: list[dict[str, Any]],
    *,
    rng: np.random.Generator,
    baseline: str | None = None,
    reps: int = stats.DEFAULT_REPS,
) -> dict[str, Any]:
    """The ranking of the learners in ``runs`` with 95 % stratified-bootstrap intervals.

    Args:
        runs: run records (checked by :func:`check_runs`; error / timeout records
            count as failed runs).
        rng: the bootstrap's generator; the intervals are drawn in a fixed order
            (learners, then strata, sorted), so the same runs and seed give the same
            numbers.
        baseline: the learner label the probability of improvement is taken against
            (default :data:`DEFAULT_BASELINE`).
        reps: bootstrap resamples per interval.

    Returns:
        A JSON-able document: ``format``, ``format_version``, ``confidence``,
        ``method``, ``reps``, ``baseline``, ``strata`` (each :meth:`Stratum.to_dict`),
        ``learners`` (best first: ``learner``, ``rank`` (1 = best; equal figures share
        a rank; None, and listed last, for a learner whose every run failed),
        ``strata`` (how many it has),
        ``missing_strata`` (labels), ``runs``, ``failed``, ``solved_rate``,
        ``evaluation_success``, ``iqm`` (of evaluation success), ``perturbed_success``
        (:func:`envs.outputs.robustness.perturbed_intervals`: per profile and scale of
        the runs' robustness curves, ``[]`` without), and
        ``probability_of_improvement`` over the baseline on the strata both have, with
        ``shared_strata``; each figure ``{"value", "low", "high"}`` in [0, 1], or None
        where it is undefined) and ``per_stratum`` (per stratum and learner ``runs``,
        ``failed``, ``seeds``, ``solved_rate``, ``evaluation_success``,
        ``perturbed_success`` and ``probability_of_improvement``); ``failed_strata``:
        the strata whose every run failed (each with ``failed``), left out of the ranking.

    Raises:
        UnknownNameError: ``baseline`` is not a learner of the runs (the message lists them).
        ConfigError: no ok run at all.
    """
    from envs.exceptions import UnknownNameError

    table = _table(runs)
    everyone = sorted({lab for cells in table.values() for lab in cells})
    failures = {lab: sum(cs[lab].failed for cs in table.values() if lab in cs) for lab in everyone}
    # a stratum without one ok run ranks nobody: listed apart, not counted as missing
    failed_only = [s for s, cells in table.items() if not any(c.seeds for c in cells.values())]
    failed_strata = [
        {**s.to_dict(), "failed": sum(c.failed for c in table[s].values())} for s in failed_only
    ]
    table = {s: cells for s, cells in table.items() if s not in failed_only}
    learners = [lab for lab in everyone if any(c.get(lab) and c[lab].seeds for c in table.values())]
    if not learners:
        raise ConfigError("no successful run record to rank (every run failed or timed out)")
    chosen = DEFAULT_BASELINE if baseline is None else baseline
    if chosen not in learners:
        what = "the default baseline" if baseline is None else "unknown baseline"
        raise UnknownNameError(
            f"{what} {chosen!r} has no run in the stores; valid: {', '.join(learners)}"
        )

    def boot(strata: list[list[float]], statistic: stats.Statistic) -> dict[str, float]:
        return stats.stratified_bootstrap(strata, statistic, rng=rng, reps=reps).to_dict()

    def improvement(x: list[_Cell], y: list[_Cell]) -> dict[str, float] | None:
        if not x:
            return None
        pairs = [s for a, b in zip(x, y, strict=True) for s in (a.evaluation, b.evaluation)]
        return boot(pairs, stats.probability_of_improvement)

    rows, unranked = [], []
    for lab in everyone:
        have = [s for s, cells in table.items() if lab in cells and cells[lab].seeds]
        cells = [table[s][lab] for s in have]
        shared = [s for s in have if table[s].get(chosen) and table[s][chosen].seeds]
        row: dict[str, Any] = {
            "learner": lab,
            "rank": None,
            "strata": len(have),
            "missing_strata": [s.label for s in table if s not in have],
            "runs": sum(len(c.seeds) for c in cells),
            "failed": failures[lab],
            "solved_rate": None,
            "evaluation_success": None,
            "iqm": None,
            "probability_of_improvement": None,
            "shared_strata": len(shared),
            "perturbed_success": [],
        }
        if not cells:  # only failed runs: listed, not ranked
            unranked.append(row)
            continue
        row["solved_rate"] = boot([c.solved for c in cells], stats.mean_of_strata)
        row["evaluation_success"] = boot([c.evaluation for c in cells], stats.mean_of_strata)
        row["iqm"] = boot([c.evaluation for c in cells], stats.iqm)
        row["perturbed_success"] = robustness.perturbed_intervals(cells, boot)
        if lab != chosen:
            x, y = [table[s][lab] for s in shared], [table[s][chosen] for s in shared]
            row["probability_of_improvement"] = improvement(x, y)
        rows.append(row)
    _rank(rows)
    rows += unranked
    per_stratum = []
    order = {row["learner"]: i for i, row in enumerate(rows)}
    for s, cells in table.items():
        base = cells.get(chosen)
        entries = []
        for lab, c in sorted(cells.items(), key=lambda kv: order.get(kv[0], len(order))):
            entry: dict[str, Any] = {"learner": lab, "runs": len(c.seeds), "failed": c.failed}
            entry["seeds"] = c.seeds
            if c.seeds:
                entry["solved_rate"] = boot([c.solved], stats.mean_of_strata)
                entry["evaluation_success"] = boot([c.evaluation], stats.mean_of_strata)
            else:
                entry["solved_rate"] = entry["evaluation_success"] = None
            entry["perturbed_success"] = robustness.perturbed_intervals([c], boot)
            ok = c.seeds and base is not None and base.seeds and lab != chosen
            entry["probability_of_improvement"] = improvement([c], [base]) if ok else None
            entries.append(entry)
        per_stratum.append({**s.to_dict(), "learners": entries})
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "confidence": stats.CONFIDENCE,
        "method": f"stratified {stats.METHOD} bootstrap (scipy.stats.bootstrap)",
        "reps": reps,
        "baseline": chosen,
        "strata": [s.to_dict() for s in table],
        "failed_strata": failed_strata,
        "learners": rows,
        "per_stratum": per_stratum,
    }
