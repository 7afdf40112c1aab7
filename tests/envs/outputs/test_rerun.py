"""Rerun recordings (envs.outputs.rerun): a short scripted run and a 2-shape LASA log, read back
with rerun's own reader and checked with the rerun CLI."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from envs.outputs.rerun import RerunHook, log_lasa  # noqa: E402
from envs.teaching.hooks import NullHook  # noqa: E402

_BENCH = Path(__file__).resolve().parents[3] / "benchmarks" / "bench_rerun.py"
EPISODES, STEPS, EVERY = 3, 200, 7


def _bench():
    spec = importlib.util.spec_from_file_location("bench_rerun", _BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_rerun"] = mod
    spec.loader.exec_module(mod)
    return mod


def _rows(path: Path) -> tuple[Counter, Counter, set[str]]:
    """Temporal rows and static rows per entity path (without the leading '/'), timelines."""
    temporal: Counter = Counter()
    static: Counter = Counter()
    timelines: set[str] = set()
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) >= 1  # the default layout travels with the file
    for chunk in reader.stream():
        entity = chunk.entity_path.lstrip("/")
        if chunk.is_static:
            static[entity] += chunk.num_rows
        else:
            temporal[entity] += chunk.num_rows
            timelines.update(chunk.timeline_names)
    return temporal, static, timelines


def _rerun_cli_verify(path: Path) -> None:
    exe = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    if not Path(exe).exists():
        pytest.skip("rerun CLI not installed")
    out = subprocess.run(
        [exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.fixture(scope="module")
def strict_rerun():
    previous = rr.strict_mode()
    rr.set_strict_mode(True)  # a malformed log call raises instead of warning
    yield
    rr.set_strict_mode(previous)


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory, strict_rerun):
    bench = _bench()
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    result = bench.drive(RerunHook(path, every=EVERY), episodes=EPISODES, steps=STEPS)
    return path, result


def test_run_recording_has_the_expected_entities(recorded_run):
    path, result = recorded_run
    temporal, static, timelines = _rows(path)
    assert {"sim_time", "episode", "step"} <= timelines
    # arm geometry: static primitives under each link, a transform per logged step
    links = [f"world/arm/link{i}" for i in range(1, 8)]
    train = EPISODES - 1
    transitions = 2 * train  # the teacher takes over and releases once per training episode
    # every EVERY-th step of each episode, plus the take-over and release steps
    start, stop = _bench().teacher_window(STEPS, "train")
    extra = sum(1 for k in (start, stop) if k % EVERY)
    logged = EPISODES * len(range(0, STEPS, EVERY)) + train * extra
    assert extra > 0  # the test covers a transition off the regular grid
    for link in links:
        assert temporal[link] == logged, link
        assert any(e.startswith(link + "/") for e in static), link
    assert static["world/arm/link0"] == 1  # welded to the world: one static transform
    assert static["world/arm/link1/link1_collision"] == 1
    for scene_part in ("world/scene/table_top", "world/scene/obstacle", "world/targets/goal"):
        assert static[scene_part] == 1, scene_part
    assert static["world/task/pattern"] == 1
    # per-step time series
    for series in (
        "world/ee",
        "plots/speed/commanded",
        "plots/speed/achieved",
        "plots/velocity/commanded",
        "plots/tracking_error",
        "plots/modulation/kappa",
        "plots/modulation/rotation_angle",
        "plots/teacher_active",
    ):
        assert temporal[series] == logged, series
    # paths per episode and phase, interventions of the training episodes only
    for ep in range(train):
        assert temporal[f"world/paths/train/episode_{ep:04d}"] == 1
        assert temporal[f"world/interventions/episode_{ep:04d}"] == 1
    assert temporal[f"world/paths/eval/episode_{EPISODES - 1:04d}"] == 1
    assert f"world/interventions/episode_{EPISODES - 1:04d}" not in temporal
    assert temporal["log/teacher"] == transitions
    # the current episode's trail, re-logged along the episode and cleared at its end
    assert temporal["world/trail"] >= EPISODES
    # the field, re-logged after each learning update
    for field in (
        "world/field/arrows",
        "world/field/streamlines",
        "world/field/gp_points/kappa",
        "world/field/gp_points/rotation",
        "world/field/locality/spheres",
        "world/field/locality/boundary",
        "world/field/slice",
    ):
        assert temporal[field] == train, field
    assert temporal["plots/points_kept"] == train
    # per-episode numbers
    groups = {
        "success": "fraction",
        "points_kept": "count",
        "corrections": "count",
        "tracking_error_mean": "ratio",
        "teacher_fraction": "fraction",
    }
    for key, group in groups.items():
        assert temporal[f"episodes/{group}/{key}"] == EPISODES, key
    assert static["run/info"] == 1 and static["run/result"] == 1
    assert static["run/summary"] == 2  # at the start, then with the result
    assert temporal["run/legend"] == 1 + train  # before the field, then at each update
    assert result["points_kept"] > 0


def test_run_recording_values_read_back(recorded_run):
    path, _ = recorded_run
    paths = {}
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == "/world/paths/train/episode_0000":
            paths["train"] = chunk.to_record_batch()
        if chunk.entity_path == "/world/field/gp_points/kappa":
            paths["gp"] = chunk.to_record_batch()
    # the training path has LMDS, teacher, LMDS stretches: three strips, two colours
    batch = paths["train"]
    strips = batch.column(batch.schema.get_field_index("LineStrips3D:strips"))[0].as_py()
    colors = batch.column(batch.schema.get_field_index("LineStrips3D:colors"))[0].as_py()
    assert len(strips) == 3
    assert len(set(colors)) == 2
    assert strips[0][-1] == strips[1][0]  # the stretches join
    gp = paths["gp"]
    pts = gp.column(gp.schema.get_field_index("Points3D:positions"))
    assert len(pts[0].as_py()) >= 1


def test_run_recording_passes_the_rerun_cli(recorded_run):
    _rerun_cli_verify(recorded_run[0])


def test_no_file_and_no_temporary_left_on_error(tmp_path, strict_rerun):
    bench = _bench()
    path = tmp_path / "failed.rrd"

    class Boom(RuntimeError):
        pass

    class FailingHook(RerunHook):
        def episode_end(self, *args, **kwargs):
            raise Boom

    with pytest.raises(Boom), FailingHook(path) as hook:
        bench.drive(hook, episodes=1, steps=20)
    assert list(tmp_path.iterdir()) == []


def test_dropped_hook_leaves_no_temporary(tmp_path, strict_rerun):
    import gc

    bench = _bench()
    setup = bench.make_setup()
    hook = RerunHook(tmp_path / "dropped.rrd")
    hook.run_start("t", "kuka", setup["model"], setup["data"], {})
    assert len(list(tmp_path.iterdir())) == 1  # the temporary file while recording
    del hook
    gc.collect()
    assert list(tmp_path.iterdir()) == []


def test_logging_does_not_change_the_run(tmp_path, strict_rerun):
    bench = _bench()
    setup = bench.make_setup()
    a = bench.drive(NullHook(), episodes=2, steps=80, setup=setup)
    b = bench.drive(RerunHook(tmp_path / "r.rrd", every=3), episodes=2, steps=80, setup=setup)
    assert a["episodes"] == b["episodes"]
    assert a["points_kept"] == b["points_kept"] > 0


def test_hook_arguments_are_validated(tmp_path):
    with pytest.raises(ValueError, match="every"):
        RerunHook(tmp_path / "x.rrd", every=0)
    with pytest.raises(ValueError, match="slice_axis"):
        RerunHook(tmp_path / "x.rrd", slice_axis=3)
    with pytest.raises(ValueError, match="trail_every"):
        RerunHook(tmp_path / "x.rrd", trail_every=0)
    with pytest.raises(RuntimeError):
        RerunHook(tmp_path / "x.rrd").close()


@pytest.fixture(scope="module")
def lasa_recording(tmp_path_factory, strict_rerun):
    path = tmp_path_factory.mktemp("lasa") / "lasa.rrd"
    return log_lasa(path, ["CShape", "Angle"])


def test_lasa_recording_has_one_subtree_per_shape(lasa_recording):
    temporal, static, _ = _rows(lasa_recording)
    assert not temporal  # the LASA log has no time axis
    for shape in ("CShape", "Angle"):
        for entity in (
            "field/arrows",
            "field/streamlines",
            "field/locality_boundary",
            "field/identity_ball",
            "gp_points/kappa",
            "gp_points/rotation",
            "demos/train",
            "demos/heldout",
            "rollouts/gpmds/id",
            "rollouts/linear",
            "starts/id",
            "starts/ood",
            "attractor",
            "results",
        ):
            assert static[f"lasa/{shape}/{entity}"] >= 1, (shape, entity)
    for group in ("id", "ood", "all"):
        for method in ("gpmds", "linear"):
            assert static[f"summary/success_{group}/{method}"] == 1
    assert static["summary/table"] == 1


def test_lasa_recording_values(lasa_recording):
    from lmds import lasa

    for chunk in RrdReader(lasa_recording).stream():
        if chunk.entity_path == "/lasa/CShape/demos/train":
            batch = chunk.to_record_batch()
            strips = batch.column(batch.schema.get_field_index("LineStrips2D:strips"))[0]
            assert len(strips.as_py()) == len(lasa.TRAIN_DEMOS)
            first = np.array(strips.as_py()[0])
            np.testing.assert_allclose(
                first, lasa.load("CShape").positions[0], rtol=0, atol=1e-6
            )  # stored as float32, unflipped
        if chunk.entity_path == "/summary/success_all/gpmds":
            batch = chunk.to_record_batch()
            names = [n for n in batch.schema.names if n.startswith("BarChart:values")]
            assert names


def test_lasa_recording_passes_the_rerun_cli(lasa_recording):
    _rerun_cli_verify(lasa_recording)
    assert not [p for p in lasa_recording.parent.iterdir() if p.name.endswith(".tmp")]


def _quat_rotate(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    x, y, z, w = np.ravel(q_xyzw)
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def test_logged_arm_geometry_matches_mujoco(tmp_path, strict_rerun):
    """Body transform (logged) composed with the static capsule gives MuJoCo's capsule."""
    import mujoco

    from envs.teaching.hooks import StepRecord

    bench = _bench()
    s = bench.make_setup()
    model, data = s["model"], s["data"]
    mujoco.mj_resetDataKeyframe(model, data, s["key"])
    data.qpos[:7] += np.random.default_rng(3).uniform(-0.5, 0.5, 7)
    mujoco.mj_forward(model, data)
    path = tmp_path / "pose.rrd"
    hook = RerunHook(path, every=1)
    hook.run_start("t", "kuka", model, data, {})
    hook.episode_start(0, "eval", data)
    z3 = np.zeros(3)
    x = data.site_xpos[0].copy()
    record = StepRecord(0, "eval", 0.002, x, z3, z3, z3, 0.0, False, 0.0, 0.0, False, False)
    hook.step(record, data)
    hook.episode_end(0, "eval", {})
    hook.run_end({})
    batches = {}
    for chunk in RrdReader(path).stream():
        if chunk.entity_path in ("/world/arm/link5", "/world/arm/link5/link5_collision"):
            batches[chunk.entity_path] = chunk.to_record_batch()
    body = batches["/world/arm/link5"]
    t = np.ravel(body.column(body.schema.get_field_index("Transform3D:translation"))[0].as_py())
    q = np.array(body.column(body.schema.get_field_index("Transform3D:quaternion"))[0].as_py())
    cap = batches["/world/arm/link5/link5_collision"]

    def col(name):
        return cap.column(cap.schema.get_field_index(f"Capsules3D:{name}"))[0].as_py()[0]

    length, start, cq = col("lengths"), np.array(col("translations")), np.array(col("quaternions"))
    end = start + _quat_rotate(cq, np.array([0.0, 0.0, length]))
    world = [t + _quat_rotate(q, p) for p in (start, end)]
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "arm/link5_collision")
    h = model.geom_size[g][1]
    axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
    expected = [data.geom_xpos[g] - h * axis, data.geom_xpos[g] + h * axis]
    np.testing.assert_allclose(world, expected, atol=1e-5)
    assert abs(col("radii") - model.geom_size[g][0]) < 1e-6


def test_two_dimensional_model_logs_points_kept_but_no_field(tmp_path, strict_rerun):
    from lmds import GPMDS, LinearDS

    bench = _bench()
    s = bench.make_setup()
    gp = GPMDS(LinearDS(np.zeros(2)))
    t = np.linspace(0, 1, 30)[:, None]
    gp.add_demonstration(np.hstack([1 - t, 0.3 * np.sin(3 * t)]), np.tile([-1.0, 0.5], (30, 1)))
    path = tmp_path / "2d.rrd"
    with RerunHook(path) as hook:
        hook.run_start("t", "kuka", s["model"], s["data"], {})
        hook.learning_update(0, gp, (np.zeros(3), np.ones(3)))
    temporal, _, _ = _rows(path)
    assert temporal["plots/points_kept"] == 1
    assert temporal["log/run"] == 2  # run start and the warning
    assert not [e for e in temporal if e.startswith("world/field")]


def _text(path: Path, entity: str) -> list[str]:
    out = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            name = next(n for n in batch.schema.names if n.endswith(":text"))
            out += [str(v.as_py()[0]) for v in batch.column(batch.schema.get_field_index(name))]
    return out


def test_run_recording_texts_are_short_rounded_and_complete(recorded_run):
    path, _ = recorded_run
    summary = _text(path, "/run/summary")
    assert "## Episodes" in summary[-1]
    # the key figures come first, in one table right under the title
    head = summary[-1].split("\n")[2:5]
    assert head[0].startswith("| converged | ") and "points" in head[0], head
    assert head[2].startswith(("| yes |", "| no |")), head
    logs = _text(path, "/log/run") + _text(path, "/log/teacher")
    assert all(len(line) < 160 for line in logs), max(logs, key=len)
    # no unrounded floats such as 3.4039999999
    assert not [line for line in logs if any(len(w) > 12 and w[0].isdigit() for w in line.split())]
    legend = _text(path, "/run/legend")
    assert "coolwarm" in legend[-1] and "viridis" in legend[-1]
    teacher = _text(path, "/log/teacher")
    assert sum("takes over" in t for t in teacher) == sum("releases" in t for t in teacher)


def test_slice_lies_in_the_plane_of_the_gp_points():
    from envs.outputs.rerun.field import pick_slice_axis

    rng = np.random.default_rng(0)
    lo, hi = np.array([0.46, -0.2, 0.17]), np.array([0.7, 0.2, 0.43])  # polish region
    pattern = np.column_stack([rng.uniform(0.5, 0.65, 40), rng.uniform(-0.1, 0.1, 40)])
    X = np.column_stack([pattern, np.full(40, 0.2)])  # a pattern at z = 0.2
    assert pick_slice_axis(X, lo, hi) == 2
    assert pick_slice_axis(X[:, [2, 0, 1]], lo, hi) == 0
    assert pick_slice_axis(np.zeros((0, 3)), lo, hi) == 0  # no points: thinnest region axis


def test_colour_ranges_fit_the_data():
    from envs.outputs.rerun.recording import (
        angle_colors,
        angle_range,
        clipped,
        kappa_colors,
        kappa_range,
    )

    lo, hi = kappa_range(np.array([0.2, 1.5, -0.3]))
    assert -0.3 <= lo < -0.25 and 1.3 < hi <= 1.5
    a0, a1 = angle_range(np.array([0.1, 2.05]))
    assert a0 == 0.0 and 1.9 < a1 <= 2.05
    c = kappa_colors(np.array([-1.5, 0.0, 1.5]), (-1.5, 1.5))
    assert c[0, 2] > c[0, 0] and c[2, 0] > c[2, 2]  # blue below, red above
    assert len({tuple(row) for row in c}) == 3  # the ends are not clipped together
    # one extreme value does not set the range: the rest keep their colours
    rng = np.random.default_rng(0)
    k = np.concatenate([rng.uniform(-0.9, 1.0, 200), [10.0]])
    lo, hi = kappa_range(k)
    assert hi < 1.0 and lo > -0.9
    assert clipped(k, (lo, hi)) >= 1
    full_blue, white = kappa_colors(np.array([lo, 0.0]), (lo, hi))
    assert tuple(kappa_colors(np.array([-5.0]), (lo, hi))[0]) == tuple(full_blue)  # clipped
    assert white[0] > 200 and white[1] > 200 and white[2] > 200
    # each side of 0 has its own scale: -0.45 on [-0.9, 9] is half-way to full blue
    half = kappa_colors(np.array([-0.45, 0.45]), (-0.9, 9.0))
    assert half[0, 0] < half[1, 0] - 20  # the slow-down is clearly bluer than white
    a = np.concatenate([rng.uniform(0.0, 0.5, 200), [3.0]])
    assert angle_range(a)[1] < 0.6
    top = angle_colors(np.array([angle_range(a)[1], 3.0]), angle_range(a))
    assert tuple(top[0]) == tuple(top[1])  # beyond the range: the end colour
    assert kappa_range(np.array([np.nan])) == (-0.1, 0.1)


def test_summary_puts_the_key_figures_first():
    from envs.outputs.rerun.summary import headline_table, summary_markdown

    result = {
        "converged": True,
        "episodes_to_convergence": 2,
        "evaluation_success_rate": 0.75,
        "correction_time_s": 6.556,
        "points_kept": 20,
        "metrics": {"solved": False, "train_episodes": 3},
    }
    head = headline_table(result)
    assert len(head) == 3
    assert head[0] == (
        "| converged | solved | episodes to convergence | evaluation success | teacher time [s] "
        "| points |"
    )
    assert head[2] == "| yes | no | 2 | 0.75 | 6.556 | 20 |"
    md = summary_markdown("t", {"teacher": "perfect", "seed": 0}, result).split("\n")
    assert md[2:5] == head and "teacher perfect, seed 0" in md[6]
    assert headline_table({"metrics": {}}) == []
    assert "in progress" in summary_markdown("t", {"seed": 1})


def test_camera_faces_a_drawing_plane():
    from envs.outputs.rerun.framing import camera

    lo, hi = np.array([0.55, -0.144, 0.16]), np.array([0.61, 0.144, 0.44])  # lasa-arm-v1
    centre = 0.5 * (lo + hi)
    eye, target, up = camera(lo, hi, normal=np.array([1.0, 0.0, 0.0]))
    view = (eye - target) / np.linalg.norm(eye - target)
    assert np.allclose(target, centre)
    assert view @ np.array([1.0, 0.0, 0.0]) > 0.85  # nearly face-on, about 30 degrees off
    assert np.allclose(up, [0.0, 0.0, 1.0])
    assert eye[0] > hi[0]  # on the side away from the arm (its base at the origin)
    eye2, _, _ = camera(lo, hi, normal=np.array([-1.0, 0.0, 0.0]))
    assert np.allclose(eye2, eye)  # the normal's sign does not matter
    _, _, up_h = camera(lo, hi, normal=np.array([0.0, 0.0, 1.0]))
    assert abs(up_h[2]) < 0.5  # a horizontal plane: "up" is not the normal
    eye3, _, up3 = camera(lo, hi)  # no plane: from the front-right and above
    assert eye3[2] > centre[2] and np.allclose(up3, [0.0, 0.0, 1.0])


def test_one_label_per_place():
    from envs.outputs.rerun.geometry import near

    site = np.array([0.58, 0.0, 0.3])
    assert near(site + 0.004, [site]) and not near(site + 0.05, [site])
    assert not near(site, [])


def test_lasa_bars_sit_side_by_side(lasa_recording):
    xs = {}
    for chunk in RrdReader(lasa_recording).stream():
        if chunk.entity_path.startswith("/summary/success_all/"):
            batch = chunk.to_record_batch()
            name = next(n for n in batch.schema.names if n.endswith(":abscissa"))
            tensor = batch.column(batch.schema.get_field_index(name))[0].as_py()[0]
            xs[chunk.entity_path.rsplit("/", 1)[-1]] = [float(x) for x in tensor["buffer"]]
    assert set(xs) == {"gpmds", "linear"}
    assert xs["gpmds"] == [0.0, 3.0] and xs["linear"] == [1.0, 4.0]  # side by side, a gap
