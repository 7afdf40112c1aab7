"""The static report (envs.outputs.report) on the committed LASA results and on synthetic
task runs: version 1 documents (run-level ``success``, ``episodes_to_success``, no
``solved``) here, version 2 documents in test_report_v2.py."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from envs.outputs.report import load_results, make_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
REPO = Path(__file__).resolve().parents[3]
LASA_DOC = REPO / "docs" / "report-example" / "inputs" / "lasa.json"


def _v1_doc(task: str, arm: str, seed: int, ets: int | None, *, episodes: bool = True) -> dict:
    """A version 1 task-run document, as ``lmds-bench run --json`` wrote it before the
    result had a version: ``success`` (= converged) and ``episodes_to_success``."""
    doc = {
        "task": task,
        "arm": arm,
        "seed": seed,
        "config": {"episodes": 4},
        "success": ets is not None,
        "episodes_to_success": ets,
        "correction_time_s": 1.5 + seed,
        "points_kept": 10 * (seed + 1),
        "metrics": {"final_distance_m": 0.001 * seed, "contacts": 0},
        "evaluation_success_rate": 0.9 - 0.2 * seed,
        "timings": {"wall_s": 2.0},
        "versions": {"mujoco": "4.0.1", "numpy": "2.x"},
    }
    if episodes:
        doc["episodes"] = [
            {
                "episode": e,
                "phase": "train",
                "success": ets is not None and e + 1 >= ets,
                "corrections": 5 * (3 - e),
                "points_kept": 5 * (e + 1) * (seed + 1),
                "tracking_error": {"mean": 0.1 / (e + 1), "max": 0.3},
            }
            for e in range(4)
        ]
    return doc


@pytest.fixture()
def results_dir(runs_dir) -> Path:
    """:func:`runs_dir` with the committed LASA document."""
    (runs_dir / "lasa.json").write_text(LASA_DOC.read_text())
    return runs_dir


@pytest.fixture()
def runs_dir(tmp_path) -> Path:
    root = tmp_path / "results"
    (root / "runs").mkdir(parents=True)
    docs = [
        _v1_doc("reach-obstacle", "wam", 0, 2),
        _v1_doc("reach-obstacle", "wam", 1, None),  # never converged
        _v1_doc("polish", "kuka", 0, 3),
        _v1_doc("polish", "kuka", 1, 1, episodes=False),  # no per-episode list
    ]
    for d in docs:
        name = f"{d['task']}_{d['arm']}_{d['seed']}.json"
        (root / "runs" / name).write_text(json.dumps(d))
    # a suite document holding runs, a bare minimum run, an unrelated and a broken file
    suite = {"suite": "default", "runs": [_v1_doc("lasa-arm", "kuka", 0, 2)]}
    (root / "suite.json").write_text(json.dumps(suite))
    minimal = {"task": "lasa-arm", "arm": "wam", "seed": 7, "success": False}
    (root / "minimal.json").write_text(json.dumps(minimal))
    (root / "notes.json").write_text(json.dumps({"hello": 1}))
    (root / "broken.json").write_text("{not json")
    return root


def test_load_results_classifies_files_and_upgrades_version_1(results_dir):
    found = load_results(results_dir)
    assert len(found.lasa) == 1
    assert len(found.runs) == 6  # 4 runs, 1 from the suite document, 1 minimal
    assert sorted(f for f, _ in found.skipped) == ["broken.json", "notes.json"]
    run = next(r for r in found.runs if r["task"] == "polish" and r["seed"] == 0)
    assert run["converged"] is True and run["episodes_to_convergence"] == 3
    assert "success" not in run and "episodes_to_success" not in run


def test_report_page_and_plots_from_version_1_runs(results_dir):
    page = make_report(results_dir)
    assert page == results_dir / "report" / "report.md"
    text = page.read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert set(images) == {
        "success.png",
        "episodes_to_convergence.png",
        "learning_points.png",
        "learning_tracking_error.png",
        "lasa_success.png",
    }
    for name in images:
        data = (page.parent / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 5000, name
    # the old words are gone: no run "success", no "episodes to success"
    assert "episodes to success" not in text and "| success |" not in text
    # one row per run: converged, episodes, solved (derived: marked), evaluation
    assert "| reach-obstacle | wam | – | 0 | yes | 2 | yes* | 90% | 10 | 1.5 |" in text
    assert "| reach-obstacle | wam | – | 1 | no | – | no* | 70% | 20 | 2.5 |" in text
    # the minimal run records neither evaluation nor solved: dashes, not "no"
    assert "| lasa-arm | wam | – | 7 | no | – | – | – | – | – |" in text
    assert "5 run(s) record no `solved`" in text
    # per task and arm: runs, converged, solved, episodes (median), evaluation (mean)
    assert "| reach-obstacle | wam | 2 | 1/2 | 1/2 | 2.0 | 80% | 15 |" in text
    # at a glance: solved / runs · evaluation, bold when every run was solved
    assert "| polish | kuka | 1/2 · 80% |" in text
    assert "| lasa-arm | kuka | **1/1** · 90% |" in text
    assert "`reach-obstacle`:" in text  # its metrics table
    # the LASA table: both shapes, both methods, success rates as in the JSON
    lasa = json.loads((results_dir / "lasa.json").read_text())
    for r in lasa["results"]:
        sr = r["success_rate"]
        assert f"| {r['shape']} | {r['method']} | {sr['id']:.0%} | {sr['ood']:.0%} |" in text
    assert "`broken.json`" in text and "`notes.json`" in text
    assert "## Versions" in text and "mujoco 4.0.1" in text
    assert "6 task run(s) (3 tasks x 2 arms x 1 learner; 3 seeds)" in text


def _two_runs(root: Path) -> Path:
    root.mkdir(parents=True)
    for seed in (0, 1):
        doc = _v1_doc("polish", "kuka", seed, 2, episodes=False)
        (root / f"r{seed}.json").write_text(json.dumps(doc))
    return root


def test_report_does_not_read_its_own_folder(tmp_path):
    root = _two_runs(tmp_path / "results")
    out = root / "report"
    out.mkdir()  # as a first report leaves it
    (out / "stray.json").write_text(json.dumps(_v1_doc("x", "y", 0, 1)))
    text = make_report(root).read_text()
    assert "From" in text and "2 task run(s)" in text


def test_report_with_only_minimal_runs(tmp_path):
    root = tmp_path / "r"
    root.mkdir()
    (root / "a.json").write_text(json.dumps({"task": "t", "arm": "kuka", "seed": 0}))
    out = tmp_path / "out"
    text = make_report(root, out).read_text()
    assert (out / "success.png").exists()
    assert not list(out.glob("learning_*.png"))
    assert "no learning curves" in text
    assert "## LASA" not in text


def test_learning_curve_values(runs_dir):
    from envs.outputs.report_data import _error_of
    from envs.outputs.report_plots import _band, _curves

    found = load_results(runs_dir)
    wam = [r for r in found.runs if r["task"] == "reach-obstacle"]
    errors = _curves(wam, _error_of)
    assert list(errors) == [1, 2, 3, 4]  # training episodes, counted from 1
    np.testing.assert_allclose([np.mean(v) for v in errors.values()], [0.1, 0.05, 0.1 / 3, 0.025])
    kept = _curves(wam, lambda ep: ep["points_kept"])
    assert kept[1] == [5, 10] and kept[4] == [20, 40]  # seed 0 and seed 1
    assert _band([5.0, 10.0]) == (7.5, 5.0, 10.0)  # below five runs: the range
    assert _band([1.0, 2.0, 3.0, 4.0, 100.0]) == (3.0, 2.0, 4.0)  # then the quartiles


def test_missing_folder_raises(tmp_path):
    with pytest.raises(FileNotFoundError):
        make_report(tmp_path / "nope")


def test_report_next_to_its_results(tmp_path):
    """An out_dir that holds the results folder still reads every result."""
    root = _two_runs(tmp_path / "results")
    text = make_report(root, root.parent).read_text()
    assert "2 task run(s)" in text and "0 LASA result file(s)" in text


def test_runs_found_twice_count_once_and_teachers_never_mix(tmp_path):
    root = tmp_path / "results"
    (root / "suite").mkdir(parents=True)
    runs = []
    for teacher, ets in (("perfect", 2), ("none", None)):
        for seed in (0, 1):
            doc = {**_v1_doc("polish", "kuka", seed, ets), "teacher": teacher}
            runs.append(doc)
            (root / "suite" / f"polish_{teacher}_{seed}.json").write_text(json.dumps(doc))
    (root / "suite.json").write_text(json.dumps({"runs": runs}))  # the same runs again
    found = load_results(root)
    assert len(found.runs) == 4 and len(found.duplicates) == 4
    text = make_report(root).read_text()
    assert "| polish / perfect | kuka | 2 | 2/2 | 1/2 |" in text
    assert "| polish / none | kuka | 2 | 0/2 | 0/2 |" in text
    assert "4 run(s) found twice counted once" in text
