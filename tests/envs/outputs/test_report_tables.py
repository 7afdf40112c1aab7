"""Report tables name the teacher; the learning curves leave out constant quantities."""

from __future__ import annotations

import json

from envs.outputs.report import make_report
from envs.outputs.report_plots import _constant


def _doc(arm: str, teacher: str, seed: int, final: float) -> dict:
    return {
        "task": "reach-obstacle-v1",
        "arm": arm,
        "teacher": teacher,
        "seed": seed,
        "config": {},
        "success": teacher != "none",
        "episodes_to_convergence": 2 if teacher != "none" else None,
        "correction_time_s": 0.0,
        "points_kept": 7,
        "metrics": {"eval_final_distance_m_mean": final, "first_episode_success": False},
        "evaluation_success_rate": 1.0 if teacher != "none" else 0.0,
        "episodes": [
            {
                "episode": e,
                "phase": "train",
                "success": e == 1,
                "points_total": 7,
                "correction_time_s": 0.0,
                "tracking_error_mean": 0.01 * (e + 1),
            }
            for e in range(2)
        ],
        "timings": {"total_s": 1.0},
        "versions": {},
    }


def test_metrics_rows_of_two_teachers_on_one_arm_are_told_apart(tmp_path):
    res = tmp_path / "results"
    res.mkdir()
    for i, teacher in enumerate(("perfect", "none")):
        (res / f"r{i}.json").write_text(json.dumps(_doc("kuka", teacher, 0, 0.001 * (i + 1))))
    md = make_report(res, tmp_path / "out").read_text()
    assert "| arm | teacher | seed |" in md
    assert "| kuka | perfect | 0 | 0.001 |" in md
    assert "| kuka | none | 0 | 0.002 |" in md
    assert "first_episode_success`: 1 when the first training episode ended in success" in md


def test_learning_curves_leave_out_rows_constant_everywhere(tmp_path):
    res = tmp_path / "results"
    res.mkdir()
    (res / "a.json").write_text(json.dumps(_doc("kuka", "perfect", 0, 0.001)))
    out = tmp_path / "out"
    md = make_report(res, out).read_text()
    assert (out / "learning_tracking_error.png").read_bytes()[:4] == b"\x89PNG"
    # points kept and the correction time are constant: said, not drawn
    assert not (out / "learning_points.png").exists()
    assert not (out / "learning_teacher_time.png").exists()
    assert "points kept after the episode: 7 in every training episode of every run" in md
    assert "correction time in the episode [s]: 0 in every training episode" in md
    assert _constant([7.0, 7.0]) and _constant([0.0]) and not _constant([0.0, 1e-6])
    assert not _constant([])


def test_report_warns_when_results_were_made_off_the_lock(tmp_path):
    from envs.provenance import locked_versions

    res = tmp_path / "results"
    res.mkdir()
    on_lock = _doc("kuka", "perfect", 0, 0.001)
    locked = locked_versions()
    on_lock["versions"] = {"mujoco": locked["mujoco"], "python": "3.11.7"}
    (res / "a.json").write_text(json.dumps(on_lock))
    md = make_report(res, tmp_path / "out1").read_text()
    assert "Warning" not in md
    off = _doc("wam", "perfect", 1, 0.001)
    off["versions"] = {"mujoco": "3.0.0", "python": "3.11.7"}
    (res / "b.json").write_text(json.dumps(off))
    md = make_report(res, tmp_path / "out2").read_text()
    assert md.count("> **Warning.**") == 2  # at the top and under Versions
    assert "mujoco" in md.split("> **Warning.**")[1].split("\n")[0]
