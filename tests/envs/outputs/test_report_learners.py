"""The report compares learners when the results hold several (tables and one plot per task).

The runs are version 1 documents of the time learners were added: ``success`` beside
``converged`` and ``solved``."""

from __future__ import annotations

import json

from envs.outputs.report import make_report


def _run(learner: str | None, arm: str, seed: int, success: bool, points: int) -> dict:
    doc = {
        "task": "reach-obstacle-v1",
        "arm": arm,
        "teacher": "perfect",
        "seed": seed,
        "config": {},
        "success": success,
        "converged": success,
        "solved": success and learner != "none",
        "episodes_to_convergence": 2 if success else None,
        "correction_time_s": 3.0 if success else 6.0,
        "points_kept": points,
        "metrics": {},
        "evaluation_success_rate": 1.0 if success else 0.5,
        "episodes": [],
        "timings": {"total_s": 1.0, "learning_s": 0.25, "query_s": 0.002, "queries": 1000},
        "versions": {},
    }
    if learner is not None:
        doc["learner"] = learner
        doc["learner_settings"] = {}
    return doc


def test_two_learners_get_a_comparison_table_and_plot(tmp_path):
    res = tmp_path / "results"
    res.mkdir()
    # same task, arm, teacher, seed and config: only the learner tells them apart
    for seed in (0, 1):
        (res / f"g{seed}.json").write_text(json.dumps(_run(None, "wam", seed, True, 40)))
        (res / f"n{seed}.json").write_text(json.dumps(_run("none", "wam", seed, seed == 0, 0)))
    out = tmp_path / "out"
    md = make_report(res, out).read_text()
    assert "4 task run(s)" in md  # not deduplicated across learners
    assert "## Learners compared" in md
    assert "### reach-obstacle-v1 / perfect" in md
    assert "| gpmds | wam | 2 | 100% | 100% | 100% | 2.0 | 3 | 40 | 0.25 | 2.0 |" in md
    assert "| none | wam | 2 | 50% | 0% | 75% | 2.0 | 4.5 | 0 | 0.25 | 2.0 |" in md
    png = out / "learners_reach-obstacle-v1_perfect.png"
    assert png.read_bytes()[:4] == b"\x89PNG"
    # the per-task summary is the learners' table, not repeated under every run
    assert "Over seeds, per task, learner and arm: the tables of *Learners compared*" in md
    assert "Per task, teacher and arm (over seeds)" not in md
    # the glance table: one column per learner
    assert "| reach-obstacle-v1 / perfect | wam | **2/2** · 100% | 0/2 · 75% |" in md


def test_one_learner_gets_no_comparison(tmp_path):
    res = tmp_path / "results"
    res.mkdir()
    (res / "a.json").write_text(json.dumps(_run("gpmds", "wam", 0, True, 40)))
    md = make_report(res, tmp_path / "out").read_text()
    assert "Learners compared" not in md
    assert "| reach-obstacle-v1 / perfect | wam | 1 | 1/1 | 1/1 |" in md


def _lasa(learner: str, success: float) -> dict:
    row = {"shape": "Sshape", "success_rate": {"id": success, "ood": success, "all": success}}
    summary = {
        "shapes": 1,
        "success_rate_id": success,
        "success_rate_ood": success,
        "mean_reference_distance_id": 0.02,
        "mean_reference_distance_ood": 0.05,
        "velocity_mse_heldout_median": 0.01,
        "points_kept_mean": 10,
        "learn_s_mean": 0.3,
        "query_us_mean": 80.0,
        "reach_fraction_mean": success,
        "spurious_total": 3,
        "spurious_stable_total": 1,
        "shapes_with_spurious": 1,
    }
    return {
        "protocol": "lasa-rollouts-v4",
        "learner": learner,
        "results": [{**row, "method": learner}, {**row, "method": "linear"}],
        "summary": {learner: summary, "linear": summary},
    }


def test_lasa_section_has_one_row_per_learner(tmp_path):
    res = tmp_path / "results"
    res.mkdir()
    (res / "lasa_gpmds.json").write_text(json.dumps(_lasa("gpmds", 1.0)))
    (res / "lasa_gmr.json").write_text(json.dumps(_lasa("gmr", 0.25)))
    md = make_report(res, tmp_path / "out").read_text()
    section = md.split("One row per learner")[1].split("\n\n")[1]
    rows = [line for line in section.splitlines() if line.startswith("| ") and "---" not in line]
    assert [r.split(" | ")[0] for r in rows[1:]] == ["| gmr", "| linear", "| gpmds"]
    assert "| gmr | 25% | 25% | 0.0200 | 0.0500 | 0.0100 | 25% | 3 [1] (1) |" in section
