"""The default layout of a task recording, read back from the .rrd: the force view of polish
in sight, each label drawn once, the camera framed from the task's geometry (issue 22)."""

from __future__ import annotations

import importlib.util
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from envs.outputs.rerun import RerunHook  # noqa: E402
from envs.outputs.rerun.framing import (  # noqa: E402
    ACROSS_ELEVATION_DEG,
    SURFACE_ARM_ALPHA,
    SURFACE_TILT_DEG,
    frame_task,
)
from envs.outputs.rerun.geometry import Labels, site_labels  # noqa: E402
from envs.teaching.loop import run_task  # noqa: E402

SHORT = {"max_episodes": 1, "time_limit": 3.0, "n_eval_starts": 1}
TABS = 1  # rerun.blueprint.components.ContainerKind.Tabs
_BENCH = Path(__file__).resolve().parents[3] / "benchmarks" / "bench_rerun.py"


def _value(batch, name):
    if name not in batch.schema.names:
        return None
    return batch.column(batch.schema.get_field_index(name)).to_pylist()[-1]


def _blueprint(path: Path) -> tuple[dict, dict]:
    """Views {id: {class, name, query, eye...}} and containers {id: {kind, contents,
    active}} of the recording's blueprint (ids as the containers list them)."""
    reader = RrdReader(path)
    views: dict = defaultdict(dict)
    containers: dict = defaultdict(dict)
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        parts = chunk.entity_path.strip("/").split("/")
        key = "/".join(parts[:2])
        if parts[0] == "view":
            view = views[key]
            if len(parts) == 2:
                view["class"] = _value(batch, "ViewBlueprint:class_identifier")[0]
                view["name"] = _value(batch, "ViewBlueprint:display_name")[0]
            elif parts[2] == "ViewContents":
                view["query"] = _value(batch, "ViewContents:query")
            elif parts[2] == "EyeControls3D":
                view["eye"] = np.array(_value(batch, "EyeControls3D:position")[0])
                view["look"] = np.array(_value(batch, "EyeControls3D:look_target")[0])
        elif parts[0] == "container":
            active = _value(batch, "ContainerBlueprint:active_tab")
            containers[key] = {
                "kind": _value(batch, "ContainerBlueprint:container_kind")[0],
                "contents": _value(batch, "ContainerBlueprint:contents") or [],
                "active": active[0] if active else None,
            }
    return dict(views), dict(containers)


def _in_sight(key: str, containers: dict) -> bool:
    """True when the view or container ``key`` shows without a click: under every Tabs
    container above it, it is (inside) the active tab (the first one when none is set)."""
    parent = {c: k for k, box in containers.items() for c in box["contents"]}
    while key in parent:
        box = containers[parent[key]]
        if box["kind"] == TABS and key != (box["active"] or box["contents"][0]):
            return False
        key = parent[key]
    return True


def _labels(path: Path) -> dict[str, set[str]]:
    """Each label text drawn in the recording -> the entities that carry it (hidden ones,
    ``show_labels`` false, left out)."""
    out: dict[str, set[str]] = defaultdict(set)
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if not name.endswith(":labels"):
                continue
            shown = name.replace(":labels", ":show_labels")
            hidden = _value(batch, shown)
            if hidden is not None and not any(hidden):
                continue
            for row in batch.column(batch.schema.get_field_index(name)).to_pylist():
                for text in row or []:
                    out[text].add(chunk.entity_path)
    return dict(out)


@pytest.fixture(scope="module")
def polish_v2(tmp_path_factory):
    """The issue's case, shortened: polish-v2 on the KUKA arm, seed 700."""
    previous = rr.strict_mode()
    rr.set_strict_mode(True)
    try:
        path = tmp_path_factory.mktemp("layout") / "polish-v2.rrd"
        result = run_task(
            "polish-v2", "kuka", 700, "perfect", SHORT, hook=RerunHook(path)
        ).to_dict()
    finally:
        rr.set_strict_mode(previous)
    return path, result


def test_polish_v2_shows_the_force_view_by_default(polish_v2):
    path, _ = polish_v2
    views, containers = _blueprint(path)
    force = [k for k, v in views.items() if v.get("query") == ["plots/force/**"]]
    assert len(force) == 1
    assert views[force[0]]["class"] == "TimeSeries"
    assert "band" in views[force[0]]["name"]
    assert _in_sight(force[0], containers)  # not a tab behind another one
    # the other time series stay in their tabs, the first (speed) in sight
    speed = next(k for k, v in views.items() if v.get("query") == ["plots/speed/**"])
    kappa = next(k for k, v in views.items() if v.get("query") == ["plots/modulation/kappa"])
    assert _in_sight(speed, containers) and not _in_sight(kappa, containers)


def test_polish_v2_logs_the_force_band(polish_v2):
    path, result = polish_v2
    values: dict[str, list[float]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        if chunk.entity_path.startswith("/plots/force/band_") and not chunk.is_static:
            batch = chunk.to_record_batch()
            col = batch.column(batch.schema.get_field_index("Scalars:scalars")).to_pylist()
            values[chunk.entity_path] += [v[0] for v in col]
    target, band = result["config"]["target_force"], result["config"]["force_band"]
    assert np.allclose(values["/plots/force/band_low"], target * (1 - band))
    assert np.allclose(values["/plots/force/band_high"], target * (1 + band))
    assert len(values["/plots/force/band_low"]) > 10


def test_each_label_is_drawn_once(polish_v2):
    path, result = polish_v2
    labels = _labels(path)
    assert {"spot", "target"} <= set(labels)
    for text, entities in labels.items():
        assert len(entities) == 1, (text, entities)
    # "spot" names the surface point; the site at the attractor is the target
    assert labels["spot"] == {"/world/task/spot"}
    assert labels["target"] == {"/world/targets/spot"}
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == "/world/task/spot":
            batch = chunk.to_record_batch()
            pos = batch.column(batch.schema.get_field_index("Points3D:positions")).to_pylist()
            np.testing.assert_allclose(pos[0][0], result["geometry"]["spot"], atol=1e-6)


def test_polish_v2_camera_looks_down_on_the_pattern_from_away_from_the_arm(polish_v2):
    path, result = polish_v2
    views, _ = _blueprint(path)
    eyes = [v for v in views.values() if v.get("class") == "3D"]
    assert len(eyes) == 3
    n = np.array(result["geometry"]["surface"]["normal"])
    pattern = np.array(result["geometry"]["pattern"])
    for v in eyes:
        sight = v["eye"] - v["look"]
        sight /= np.linalg.norm(sight)
        angle = np.degrees(np.arccos(sight @ n))
        assert abs(angle - SURFACE_TILT_DEG) < 1.0  # above the surface, tilted off its normal
        away = v["look"][:2] / np.linalg.norm(v["look"][:2])  # the base is at the origin
        assert sight[:2] @ away > 0.3  # from the side away from the arm's base
        # the pattern lies around the point looked at
        assert np.linalg.norm(pattern.mean(axis=0) - v["look"]) < 0.05


def test_polish_arm_is_translucent(polish_v2):
    path, _ = polish_v2
    alphas = []
    for chunk in RrdReader(path).stream():
        moving = chunk.entity_path.startswith("/world/arm/link")
        if moving and not chunk.entity_path.startswith("/world/arm/link0") and chunk.is_static:
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if name.endswith(":colors"):
                    for row in batch.column(batch.schema.get_field_index(name)).to_pylist():
                        alphas += [c & 0xFF for c in row]
    assert alphas and max(alphas) <= round(SURFACE_ARM_ALPHA * 255)


def test_a_task_without_force_has_no_force_view(tmp_path):
    spec = importlib.util.spec_from_file_location("bench_rerun", _BENCH)
    bench = importlib.util.module_from_spec(spec)
    sys.modules["bench_rerun"] = bench
    spec.loader.exec_module(bench)
    path = tmp_path / "reach.rrd"
    bench.drive(RerunHook(path), episodes=1, steps=30)
    views, _ = _blueprint(path)
    assert not [v for v in views.values() if v.get("query") == ["plots/force/**"]]
    assert [v for v in views.values() if v.get("query") == ["plots/speed/**"]]


# ---------------------------------------------------------------------------- pure helpers
def test_labels_one_per_text_and_per_place():
    labels = Labels()
    a, b = np.array([0.5, 0.0, 0.2]), np.array([0.5, 0.0, 0.14])
    assert labels.claim("spot", a, "world/targets/spot") == "spot"
    assert labels.claim("spot", a, "world/targets/spot") == "spot"  # the same entity again
    assert labels.claim("spot", b, "world/task/spot") is None  # the text elsewhere
    assert labels.claim("spot", a, "world/task/spot") is None  # the text on another entity
    assert labels.claim("x*", a + 0.004, "world/field/attractor") is None  # the place named
    assert labels.claim("x*", b, "world/field/attractor") == "x*"
    assert len(labels.places) == 2


def test_a_site_named_like_another_task_point_takes_the_name_of_its_place():
    attractor, spot = np.array([0.55, 0.03, 0.2]), np.array([0.55, 0.03, 0.14])
    points = {"target": attractor, "spot": spot}
    assert site_labels([("spot", attractor)], points) == ["target"]
    assert site_labels([("spot", attractor)], {"spot": spot}) == ["spot site"]
    assert site_labels([("spot", spot)], points) == ["spot"]  # polish-v1: they coincide
    assert site_labels([("target", attractor)], points) == ["target"]


def test_reach_is_seen_across_its_motion_from_away_from_the_base():
    start, target = np.array([0.5, 0.1, 0.26]), np.array([0.66, -0.1, 0.2])
    wall = {"pos": [0.58, 0.0, 0.135], "size": [0.02, 0.08, 0.135], "quat": [1, 0, 0, 0]}
    info = {
        "config": {},
        "geometry": {"target": target.tolist(), "obstacles": [wall]},
        "region": [[0.46, -0.2, 0.17], [0.7, 0.2, 0.43]],
    }
    info["config"]["train_start_center"] = start.tolist()
    f = frame_task(info, np.zeros(3))
    assert f.kind == "reach"
    sight = (f.eye - f.target) / np.linalg.norm(f.eye - f.target)
    motion = (target - start)[:2] / np.linalg.norm((target - start)[:2])
    assert abs(sight[:2] @ motion) < 1e-9  # across the motion
    assert sight[:2] @ f.target[:2] > 0  # the base (origin) behind the region
    assert np.degrees(np.arcsin(sight[2])) == pytest.approx(ACROSS_ELEVATION_DEG)
    # framed on the motion and the wall's upper part, not on the table under it
    assert 0.17 < f.target[2] < 0.26
    assert frame_task({}) is None


def test_a_drawing_plane_is_faced_and_a_surface_looked_down_on():
    plane = {
        "config": {"plane_u": [0, 1, 0], "plane_v": [0, 0, 1]},
        "region": [[0.55, -0.14, 0.16], [0.61, 0.14, 0.44]],
    }
    f = frame_task(plane)
    assert f.kind == "plane" and f.eye[0] > 0.61 and f.arm_alpha is not None
    flat = {"geometry": {"surface": {"center": [0.58, 0, 0.185]}, "target": [0.58, 0, 0.2]}}
    g = frame_task(flat)
    sight = (g.eye - g.target) / np.linalg.norm(g.eye - g.target)
    assert g.kind == "surface"
    assert np.degrees(np.arccos(sight[2])) == pytest.approx(SURFACE_TILT_DEG)
    assert sight[0] > 0  # tilted towards +x, away from the base at the origin
