"""The polish-v2 recording: the contact force as a time series and as arrows at the contact,
read back from the .rrd with rerun's reader."""

from __future__ import annotations

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from envs.outputs.rerun import RerunHook  # noqa: E402
from envs.teaching.loop import run_task  # noqa: E402


def _column(batches, name):
    """The values of component ``name`` over the temporal chunks, in step order."""
    rows = []
    for b in batches:
        if name not in b.schema.names or "step" not in b.schema.names:
            continue  # the static series declaration
        steps = b.column(b.schema.get_field_index("step")).to_pylist()
        values = b.column(b.schema.get_field_index(name)).to_pylist()
        rows.extend(zip(steps, values, strict=True))
    return [v for _, v in sorted(rows, key=lambda r: r[0])]


def test_polish_v2_recording_has_the_force_series_and_arrows(tmp_path):
    previous = rr.strict_mode()
    rr.set_strict_mode(True)
    try:
        path = tmp_path / "polish.rrd"
        cfg = {"max_episodes": 1, "time_limit": 3.0, "n_eval_starts": 1}
        result = run_task(
            "polish-v2", "kuka", 0, "none", cfg, hook=RerunHook(path, every=5)
        ).to_dict()
    finally:
        rr.set_strict_mode(previous)
    batches: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        batches.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    assert "/plots/force/target" in batches
    normal = np.array([v[0] for v in _column(batches["/plots/force/normal"], "Scalars:scalars")])
    steps = sum(e["steps"] for e in result["episodes"] + result["evaluation"])
    assert len(normal) == pytest.approx(steps / 5, abs=3)
    assert normal[0] == 0.0  # the episode starts above the surface
    pressing = np.abs(normal - 10.0) < 3.0
    assert pressing.sum() > 0.3 * len(normal)  # most of the time after the approach
    vectors = _column(batches["/world/contact_force"], "Arrows3D:vectors")
    origins = _column(batches["/world/contact_force"], "Arrows3D:origins")
    assert len(vectors) == len(normal)
    v = np.array([a[0] for a in vectors])
    o = np.array([a[0] for a in origins])
    # the arrow is the surface's push on the tool (along the outward normal, 4 mm per N)
    n = np.array(result["geometry"]["surface"]["normal"])
    assert np.all(v[pressing] @ n > 0.004 * 7.0)
    assert np.allclose(np.linalg.norm(v[~pressing & (normal == 0.0)], axis=1), 0.0)
    # the contact point lies on the surface plane, under the attractor's plane
    spot = np.array(result["geometry"]["spot"])
    assert np.all(np.abs((o[pressing] - spot) @ n) < 2e-3)
