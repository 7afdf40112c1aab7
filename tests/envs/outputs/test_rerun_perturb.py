"""Perturbations in a recording: the push drawn as an arrow at the end effector while it
acts, cleared after; a jumped target drawn where it went (read back from the .rrd)."""

from __future__ import annotations

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from envs.outputs.rerun import RerunHook  # noqa: E402
from envs.outputs.rerun.perturb import ARROW_M_PER_N  # noqa: E402
from envs.teaching.loop import run_task  # noqa: E402

EVAL = {"eval_starts": [[0.5, 0.1, 0.26]], "max_episodes": 1}


def _columns(path, entity):
    """Every logged row of ``entity``: a list of {column: value} (Clear rows included)."""
    rows = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        for i in range(batch.num_rows):
            rows.append({n: batch.column(n)[i].as_py() for n in batch.schema.names})
    return rows


def test_a_push_is_an_arrow_at_the_end_effector_for_its_duration(tmp_path):
    path = tmp_path / "push.rrd"
    result = run_task(
        "reach-obstacle-v1",
        "wam",
        0,
        "none",
        EVAL,
        hook=RerunHook(path, every=5),
        perturb="push",
        perturb_scales=[1.0],
    ).to_dict()
    (point,) = result["perturbed"]
    rows = _columns(path, "/world/perturbation/force")
    arrows = [r for r in rows if r.get("Arrows3D:vectors")]
    assert arrows, rows[:2]
    for r in arrows:
        (v,) = r["Arrows3D:vectors"]
        n = float(np.linalg.norm(v)) / ARROW_M_PER_N  # the force [N]
        assert 0.5 * point["force_N"] <= n <= 1.5 * point["force_N"] + 1e-6
        assert r["Arrows3D:labels"][0] == f"push {n:.0f} N"
    assert len(rows) > len(arrows)  # cleared after each push
    assert not _columns(path, "/world/perturbation/target")


def test_a_jumped_target_is_drawn_where_it_went(tmp_path):
    path = tmp_path / "jump.rrd"
    run_task(
        "reach-obstacle-v1",
        "wam",
        0,
        "none",
        EVAL,
        hook=RerunHook(path, every=5),
        perturb="target-jump",
        perturb_scales=[1.0],
    )
    rows = [r for r in _columns(path, "/world/perturbation/target") if r.get("Points3D:positions")]
    assert rows and rows[0]["Points3D:labels"] == ["target (moved)"]
    assert not [r for r in _columns(path, "/world/perturbation/force") if r.get("Arrows3D:vectors")]
