"""Slow: whole runs of the session tasks and of an effort curve; a resumed sweep of sessions."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from envs.outputs.report import make_report
from envs.teaching.loop import run_task

pytestmark = pytest.mark.slow

QUICK = {"max_episodes": 1, "n_eval_starts": 1}


def _no_timings(doc: dict) -> dict:
    return {k: v for k, v in doc.items() if k not in ("timings", "versions")}


def _check_shape(s: dict, K: int) -> None:
    R = s["retention"]
    assert len(R) == K and all(len(row) == K for row in R)
    for i in range(K):
        for j in range(K):
            assert (R[i][j] is None) == (j > i)
            if j <= i:
                assert 0.0 <= R[i][j] <= 1.0
    assert len(s["per_session"]) == K
    assert (s["backward_transfer"] is None) == (K == 1)


def test_a_short_reach_session_run_fills_the_lower_triangle_the_same_for_the_same_seed(tmp_path):
    a = run_task("reach-sessions-v1", "wam", 2, config=QUICK).to_dict()
    b = run_task("reach-sessions-v1", "wam", 2, config=QUICK).to_dict()
    _check_shape(a["sessions"], 3)
    assert a["sessions"] == b["sessions"]
    assert _no_timings(a) == _no_timings(b)
    assert [e["session"] for e in a["episodes"]] == [0, 1, 2]
    assert len(a["evaluation"]) == 3 and len(a["sessions"]["retention_episodes"]) == 3
    assert a["result_version"] == 4 and a["effort_curve"] is None
    (tmp_path / "run.json").write_text(json.dumps(a))
    page = make_report(tmp_path, tmp_path / "report").read_text()
    assert "retention.png" in page and (tmp_path / "report" / "retention.png").stat().st_size


def test_a_short_polish_session_run_gives_a_two_by_two_matrix():
    doc = run_task("polish-sessions-v1", "wam", 0, config=QUICK).to_dict()
    _check_shape(doc["sessions"], 2)
    assert [e["session"] for e in doc["evaluation"]] == [0, 1]


def test_an_effort_curve_changes_nothing_of_the_training(tmp_path):
    cfg = {"max_episodes": 2}
    plain = run_task("reach-obstacle-v1", "wam", 0, config=cfg).to_dict()
    curved = run_task("reach-obstacle-v1", "wam", 0, config={**cfg, "effort_curve_starts": 2})
    doc = curved.to_dict()
    assert doc["episodes"] == plain["episodes"] and doc["evaluation"] == plain["evaluation"]
    curve = doc["effort_curve"]
    assert len(curve["points"]) == 1 + len(doc["episodes"])
    assert curve["points"][0]["teacher_time_s"] == 0.0
    assert curve["points"][-1]["teacher_time_s"] == pytest.approx(doc["correction_time_s"])
    assert 0.0 <= curve["auc"] <= 1.0 and doc["metrics"]["effort_auc"] == curve["auc"]
    assert curve["horizon_s"] == 2 * 12.0
    (tmp_path / "run.json").write_text(json.dumps(doc))
    page = make_report(tmp_path, tmp_path / "report").read_text()
    assert "effort_curves.png" in page


def _sweep(spec: Path, store: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "envs.cli", "sweep", str(spec), "--out", str(store),
         "--workers", "1"],
        capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "disable"},
        timeout=900,
    )  # fmt: skip


def test_a_resumed_sweep_of_sessions_gives_the_same_matrices(tmp_path):
    spec = tmp_path / "spec.json"
    spec.write_text(
        json.dumps(
            {
                "tasks": ["reach-sessions-v1"],
                "arms": ["wam"],
                "teachers": ["perfect"],
                "seeds": "0-1",
                "overrides": {**QUICK, "variant": "overlapping"},
            }
        )
    )
    store = tmp_path / "store"
    first = _sweep(spec, store)
    assert first.returncode == 0, first.stderr
    records = sorted(store.glob("*.json"))
    assert len(records) == 2
    before = {p.name: json.loads(p.read_text())["sessions"] for p in records}
    records[1].unlink()  # as if the sweep had stopped before its second run
    again = _sweep(spec, store)
    assert again.returncode == 0, again.stderr
    after = {p.name: json.loads(p.read_text())["sessions"] for p in sorted(store.glob("*.json"))}
    assert after == before
    for s in after.values():
        _check_shape(s, 3)
        assert s["variant"] == "overlapping"


def test_gpmds_retains_a_spot_the_next_session_cannot_reach_bit_for_bit():
    # polish-sessions-v1 draws its spots farther apart than GP-MDS's locality radius: the
    # second session's points have kernel 0 against the first's and along the first
    # spot's paths, so re-evaluated after session 2 every episode from session 1's starts
    # is the episode it was after session 1, to the last bit (docs/sessions.md)
    doc = run_task("polish-sessions-v1", "wam", 0, config={"max_episodes": 1, "n_eval_starts": 2})
    doc = doc.to_dict()
    after_1 = [e for e in doc["sessions"]["retention_episodes"] if e["session"] == 0]
    after_2 = [e for e in doc["evaluation"] if e["session"] == 0]
    assert len(after_1) == len(after_2) == 2
    assert after_1[0]["points_total"] < after_2[0]["points_total"]  # session 2 kept points

    def outcome(e: dict) -> dict:
        return {
            k: v
            for k, v in e.items()
            if k not in ("episode", "phase", "after_session", "points_total")
        }

    assert [outcome(e) for e in after_1] == [outcome(e) for e in after_2]
