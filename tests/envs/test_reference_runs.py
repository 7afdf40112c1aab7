"""Same seeds, same numbers: four reference runs pinned figure for figure.

``reference_runs.json`` (next to this file) holds the result documents, without timings
and versions, of ``reach-obstacle-v1`` (WAM seed 0, KUKA seed 2), ``polish-v1`` (KUKA
seed 0) and ``lasa-arm-v1`` (KUKA seed 0) with the perfect teacher and the default
config, derived with ``derive_reference_runs.py`` (also next to this file) before the
``envs`` package was reorganised. Each test re-runs one and asserts exact equality of
every field: per episode success, duration, interventions, points, tracking errors and
task metrics, and the run's aggregate metrics. Floats compare exactly (the JSON round
trip is exact).

polish-v1 (about 20 s) and reach-obstacle-v1 on KUKA (the same task as on WAM; lasa-arm-v1
pins the KUKA arm) run with ``-m slow``; the other two run by default.

Re-derived when the control step moved into compiled kernels (``envs/robot/_*_kernels.py``:
the IK's QP assembled in one pass and solved in closed form when no bound binds, instead
of numpy's BLAS sums and DAQP): against the references before, every count, flag, step
and failure of the four runs is the same and the floats differ by at most 1.2e-11
relative (tracking errors 5e-12 to 1.2e-11, distances and path lengths about 1e-14).

Re-derived when the config nested its GP-MDS and teacher settings (``config.gpmds``,
``config.teacher``) and lasa-arm gained ``original``: only the ``config`` entries changed
form; every other field, and every setting's value, is the same to the bit (the
lasa-arm-v1 run's ``gpmds`` holds the planar model's values, formerly ``lasa_*``). And
again for the result format's version 2 (``envs.teaching.result``): the documents before,
upgraded by ``upgrade()``, equal the new ones exactly; the same for version 3 (a clean
run's ``perturbation`` is null and its ``perturbed`` empty) and for version 4 (the
``sessions`` and ``effort_curve`` of a one-session run without a curve are null; the
config gained ``effort_curve_starts`` = 0).

Re-derived when the GP core began to sum its means point after point and to solve its
weights by a fixed-order back substitution (``lmds/_gp.py``, instead of BLAS's ``gemv``
and LAPACK's ``trtrs``, whose blocked sums group the terms by the vector's length): every
count, flag, step and failure of the four runs is the same; 33-41 floats of each run
differ, by at most 5.2e-12 relative (the evaluation episodes' mean tracking errors; the
rest below that).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

REFERENCE = Path(__file__).with_name("reference_runs.json")
_SLOW = {("polish-v1", "kuka", 0), ("reach-obstacle-v1", "kuka", 2)}


def _derive_module() -> Any:
    spec = importlib.util.spec_from_file_location(
        "derive_reference_runs", Path(__file__).with_name("derive_reference_runs.py")
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


DERIVE = _derive_module()


def _params() -> list[Any]:
    out = []
    for task, arm, seed in DERIVE.RUNS:
        marks = [pytest.mark.slow] if (task, arm, seed) in _SLOW else []
        out.append(pytest.param(task, arm, seed, marks=marks, id=f"{task}-{arm}-seed{seed}"))
    return out


def _differences(old: Any, new: Any, where: str = "") -> list[str]:
    """Paths at which two JSON documents differ (for a readable failure)."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = [f"{where}.{k}: missing" for k in old.keys() - new.keys()]
        out += [f"{where}.{k}: unexpected" for k in new.keys() - old.keys()]
        for k in old.keys() & new.keys():
            out += _differences(old[k], new[k], f"{where}.{k}")
        return out
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        pairs = enumerate(zip(old, new, strict=True))
        return [d for i, (a, b) in pairs for d in _differences(a, b, f"{where}[{i}]")]
    return [] if old == new and type(old) is type(new) else [f"{where}: {old!r} != {new!r}"]


def test_reference_file_covers_the_four_runs():
    doc = json.loads(REFERENCE.read_text())
    assert doc["teacher"] == "perfect"
    assert sorted(doc["runs"]) == sorted(DERIVE.run_key(*r) for r in DERIVE.RUNS)
    for record in doc["runs"].values():
        assert "timings" not in record and "versions" not in record
        assert record["solved"] is True  # the perfect teacher solves all four
        assert len(record["evaluation"]) >= 6


@pytest.mark.parametrize(("task", "arm", "seed"), _params())
def test_run_reproduces_the_reference_exactly(task, arm, seed):
    expected = json.loads(REFERENCE.read_text())["runs"][DERIVE.run_key(task, arm, seed)]
    record, _ = DERIVE.derive(task, arm, seed)
    diffs = _differences(expected, record)
    assert not diffs, "differs from the reference:\n" + "\n".join(diffs[:20])
    assert record == expected
