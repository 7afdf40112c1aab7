"""The static report (envs.outputs.report) on real LASA results and synthetic task-run results."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from envs.cli import main as cli_main
from envs.outputs.report import load_results, make_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run_doc(task: str, arm: str, seed: int, ets: int | None, *, episodes: bool = True) -> dict:
    """A task-run document with the key list of ``lmds-bench run --json``."""
    doc = {
        "task": task,
        "arm": arm,
        "seed": seed,
        "config": {"episodes": 4},
        "success": ets is not None,
        "episodes_to_convergence": ets,
        "correction_time_s": 1.5 + seed,
        "points_kept": 10 * (seed + 1),
        "metrics": {"final_distance_m": 0.001 * seed, "contacts": 0},
        "evaluation_success_rate": 0.5 + 0.1 * seed,
        "timings": {"wall_s": 2.0},
        "versions": {"mujoco": "4.0.1", "numpy": "2.x"},
    }
    if episodes:
        doc["episodes"] = [
            {
                "episode": e,
                "phase": "train" if e < 3 else "eval",
                "success": ets is not None and e + 1 >= ets,
                "corrections": 5 * (3 - e) if e < 3 else 0,
                "points_kept": 5 * (e + 1) * (seed + 1),
                "tracking_error": {"mean": 0.1 / (e + 1), "max": 0.3},
            }
            for e in range(4)
        ]
    return doc


@pytest.fixture(scope="module")
def lasa_json(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("lasa") / "lasa.json"
    rc = cli_main(["lasa", "--shapes", "CShape,Angle", "--json", str(path), "--workers", "1"])
    assert rc == 0
    return path


@pytest.fixture()
def results_dir(tmp_path, lasa_json) -> Path:
    root = tmp_path / "results"
    (root / "runs").mkdir(parents=True)
    (root / "lasa.json").write_text(lasa_json.read_text())
    docs = [
        _run_doc("reach-obstacle", "wam", 0, 2),
        _run_doc("reach-obstacle", "wam", 1, None),  # never succeeded
        _run_doc("polish", "kuka", 0, 3),
        _run_doc("polish", "kuka", 1, 1, episodes=False),  # no per-episode list
    ]
    for d in docs:
        name = f"{d['task']}_{d['arm']}_{d['seed']}.json"
        (root / "runs" / name).write_text(json.dumps(d))
    # a suite document holding runs, a bare minimum run, an unrelated and a broken file
    suite = {"suite": "default", "runs": [_run_doc("lasa-arm", "kuka", 0, 2)]}
    (root / "suite.json").write_text(json.dumps(suite))
    minimal = {"task": "lasa-arm", "arm": "wam", "seed": 7, "success": False}
    (root / "minimal.json").write_text(json.dumps(minimal))
    (root / "notes.json").write_text(json.dumps({"hello": 1}))
    (root / "broken.json").write_text("{not json")
    return root


def test_load_results_classifies_files(results_dir):
    found = load_results(results_dir)
    assert len(found.lasa) == 1
    assert len(found.runs) == 6  # 4 runs, 1 from the suite document, 1 minimal
    assert sorted(f for f, _ in found.skipped) == ["broken.json", "notes.json"]


def test_report_page_and_plots(results_dir):
    page = make_report(results_dir)
    assert page == results_dir / "report" / "report.md"
    text = page.read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert set(images) == {
        "success.png",
        "episodes_to_success.png",
        "learning_curves.png",
        "lasa_success.png",
    }
    for name in images:
        data = (page.parent / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 5000, name
    # one table row per run, with the missing values shown as dashes
    rows = [line for line in text.splitlines() if line.startswith("| reach-obstacle | wam |")]
    assert len(rows) == 3  # two runs and the per-task summary line
    assert "`reach-obstacle`:" in text  # its metrics table
    assert "| reach-obstacle | wam | 2 | 1/2 | 2.0 |" in text
    assert "| lasa-arm | wam | – | 7 | no | – | – | – | – |" in text  # no teacher named
    # the LASA table: both shapes, both methods, success rates as in the JSON
    lasa = json.loads((results_dir / "lasa.json").read_text())
    for r in lasa["results"]:
        sr = r["success_rate"]
        assert f"| {r['shape']} | {r['method']} | {sr['id']:.0%} | {sr['ood']:.0%} |" in text
    assert "`broken.json`" in text and "`notes.json`" in text
    assert "## Versions" in text and "mujoco 4.0.1" in text


def test_report_does_not_read_its_own_folder(results_dir):
    out = results_dir / "report"
    make_report(results_dir)
    (out / "stray.json").write_text(json.dumps(_run_doc("x", "y", 0, 1)))
    text = make_report(results_dir).read_text()
    assert "From" in text and "6 task run(s)" in text


def test_report_with_only_minimal_runs(tmp_path):
    root = tmp_path / "r"
    root.mkdir()
    (root / "a.json").write_text(json.dumps({"task": "t", "arm": "kuka", "seed": 0}))
    out = tmp_path / "out"
    text = make_report(root, out).read_text()
    assert (out / "success.png").exists()
    assert not (out / "learning_curves.png").exists()
    assert "no learning curves" in text
    assert "## LASA" not in text


def test_learning_curve_values(results_dir):
    from envs.outputs.report_data import _error_of
    from envs.outputs.report_plots import _curves

    found = load_results(results_dir)
    wam = [r for r in found.runs if r["task"] == "reach-obstacle"]
    xs, ys = _curves(wam, _error_of)
    np.testing.assert_array_equal(xs, [0, 1, 2, 3])
    np.testing.assert_allclose(ys, [0.1, 0.05, 0.1 / 3, 0.025])
    xs, kept = _curves(wam, lambda ep: ep["points_kept"])
    np.testing.assert_allclose(kept, [7.5, 15.0, 22.5, 30.0])  # mean of seeds 0 and 1


def test_missing_folder_raises(tmp_path):
    with pytest.raises(FileNotFoundError):
        make_report(tmp_path / "nope")


def test_report_next_to_its_results(results_dir):
    """An out_dir that holds the results folder still reads every result."""
    text = make_report(results_dir, results_dir.parent).read_text()
    assert "6 task run(s), 1 LASA result file(s)" in text


def test_runs_found_twice_count_once_and_teachers_never_mix(tmp_path):
    root = tmp_path / "results"
    (root / "suite").mkdir(parents=True)
    runs = []
    for teacher, ets in (("perfect", 2), ("none", None)):
        for seed in (0, 1):
            doc = {**_run_doc("polish", "kuka", seed, ets), "teacher": teacher}
            runs.append(doc)
            (root / "suite" / f"polish_{teacher}_{seed}.json").write_text(json.dumps(doc))
    (root / "suite.json").write_text(json.dumps({"runs": runs}))  # the same runs again
    found = load_results(root)
    assert len(found.runs) == 4 and len(found.duplicates) == 4
    text = make_report(root).read_text()
    assert "| polish / perfect | kuka | 2 | 2/2 |" in text
    assert "| polish / none | kuka | 2 | 0/2 |" in text
    assert "4 run(s) found twice counted once" in text
