"""lasa-arm-v2: shape drawn per seed, held-out ring starts clear of the training starts, the
two-sided criterion, and a run that learns the shape from the teacher alone."""

from __future__ import annotations

import numpy as np
import pytest

from envs.exceptions import ConfigError, UnknownNameError
from envs.tasks.lasa_arm_v2 import ShapeTracker, draw_shape
from envs.tasks.registry import make_task
from envs.teaching.loop import run_task
from lmds import lasa
from lmds.metrics import mean_reference_distance


@pytest.mark.parametrize(
    ("overrides", "error", "says"),
    [
        ({"shape": "Nope"}, UnknownNameError, "unknown LASA shape"),
        ({"n_eval_starts": 0}, ConfigError, "n_eval_starts"),
        ({"n_eval_starts": 29}, ConfigError, "n_eval_starts"),
        ({"train_start_noise": -0.001}, ConfigError, "train_start_noise"),
        ({"shape_tolerance": 0.0}, ConfigError, "shape_tolerance"),
        ({"min_episodes": 0}, ConfigError, "min_episodes"),
        ({"min_episodes": 16}, ConfigError, r"min_episodes must be in 1\.\.max_episodes \(15\)"),
        ({"gap_tolerance": -1.0}, ConfigError, "gap_tolerance"),
        ({"eval_ring_fraction": -0.1}, ConfigError, "eval_ring_fraction"),
        ({"shape": "Sshape", "n_eval_starts": 28}, ConfigError, "min_start_separation"),
    ],
)
def test_bad_configs_are_refused_with_a_message(overrides, error, says):
    with pytest.raises(error, match=says):
        make_task("lasa-arm-v2", "kuka", overrides)


def test_v1_still_needs_a_shape_name():
    with pytest.raises(UnknownNameError, match="unknown LASA shape"):
        make_task("lasa-arm-v1", "kuka", {"shape": ""})


def test_the_shape_is_drawn_from_the_seed_the_same_on_both_arms():
    names = [draw_shape(seed) for seed in range(40)]
    assert names == [draw_shape(seed) for seed in range(40)]
    assert len(set(names)) >= 15  # uniform over 30: 40 draws cover many
    for seed in (0, 7):
        wam = make_task("lasa-arm-v2", "wam", seed=seed)
        kuka = make_task("lasa-arm-v2", "kuka", seed=seed)
        assert wam.geometry()["shape"] == kuka.geometry()["shape"] == draw_shape(seed)
        assert wam.geometry()["shape_drawn"] is True
        np.testing.assert_array_equal(wam.eval_starts(), kuka.eval_starts())
    fixed = make_task("lasa-arm-v2", "kuka", {"shape": "WShape"}, seed=3)
    assert fixed.geometry()["shape"] == "WShape" and fixed.geometry()["shape_drawn"] is False


def test_the_default_ring_is_the_protocol_ood_ring():
    for name in ("Sshape", "GShape", "Leaf_1"):
        task = make_task("lasa-arm-v2", "kuka", {"shape": name})
        ring = lasa.protocol_starts(name)
        rows = ring.groups == "ood_ring"
        protocol = [task._to_world(p) for p in ring.positions[rows]]
        demos = ring.reference_demo[rows]
        for start, demo in zip(
            task.eval_starts(), task.geometry()["eval_reference_demos"], strict=True
        ):
            d = np.linalg.norm(np.array(protocol) - start, axis=1)
            j = int(np.argmin(d))
            assert d[j] < 1e-12 and demos[j] == demo


def test_eval_starts_keep_clear_of_every_training_start_on_all_shapes():
    rng = np.random.default_rng(0)
    for name in lasa.NAMES:
        task = make_task("lasa-arm-v2", "wam", {"shape": name})
        c = task.config
        train = np.array([task.training_start(rng) for _ in range(200)])
        assert len(task.eval_starts()) == c.n_eval_starts
        gap = np.linalg.norm(task.eval_starts()[:, None] - train[None], axis=2).min()
        assert gap >= c.min_start_separation, name
        held = task.geometry()["eval_reference_demos"]
        assert held[0] in lasa.HELDOUT_DEMOS  # held-out demos' ring points come first
        # each start is judged against its own reference demo
        for start, demo in zip(task.eval_starts(), held, strict=True):
            assert task.reference_demo(start) == demo
        corners_ok = task.reference_demo(train[0]) in lasa.TRAIN_DEMOS
        assert corners_ok


def _track(task, path: np.ndarray) -> ShapeTracker:
    tracker = task.tracker(path[0])
    for x in path:
        tracker.update(0.0, x, np.zeros(3), False)
        if tracker.done:
            break
    return tracker


def test_two_sided_criterion_passes_the_reference_and_fails_a_skipping_path():
    task = make_task("lasa-arm-v2", "kuka", {"shape": "Sshape"})
    start = task.eval_starts()[0]
    ref = task.reference(start)
    assert _track(task, ref).success
    # skip the first half of the shape: a one-sided distance at the same tolerance passes it
    skip = np.vstack([start, ref[500:]])
    dense = np.vstack([np.linspace(skip[i], skip[i + 1], 40) for i in range(len(skip) - 1)])
    assert mean_reference_distance(dense, ref) < task.config.shape_tolerance * task.extent
    tracker = _track(task, dense)
    assert tracker.done and not tracker.success
    assert tracker.metrics()["reference_gap_rel"] > task.config.gap_tolerance
    # the straight line of the original DS fails
    line = np.linspace(start, task.attractor, 400)
    assert not _track(task, line).success


def test_a_skip_the_mean_dilutes_is_caught_by_the_gap():
    task = make_task("lasa-arm-v2", "kuka", {"shape": "Saeghe"})
    start = task.eval_starts()[0]
    ref = task.reference(start)
    skip = np.vstack([start, ref[500:]])
    dense = np.vstack([np.linspace(skip[i], skip[i + 1], 40) for i in range(len(skip) - 1)])
    tracker = _track(task, dense)
    got = tracker.metrics()
    assert got["symmetric_distance_rel"] < task.config.shape_tolerance  # measured: 0.04
    assert got["reference_gap_rel"] > task.config.gap_tolerance  # measured: 0.23
    assert (
        not tracker.success and tracker.failure == "path missed part of the reference demonstration"
    )


def test_two_sided_criterion_at_its_boundary():
    base = make_task("lasa-arm-v2", "kuka", {"shape": "Sshape"})
    start = base.eval_starts()[0]
    ref = base.reference(start)
    # the path drawn 1 cm off the shape in the plane (then onto the attractor)
    shifted = np.vstack([ref[:-20] + 0.01 * base.basis[:, 0], ref[-1]])
    rel = _track(base, shifted).metrics()["symmetric_distance_rel"]
    assert 0.005 / base.extent < rel < 0.01 / base.extent  # both sides see the offset
    for tol, expect in ((rel * 1.01, True), (rel * 0.99, False)):
        task = make_task("lasa-arm-v2", "kuka", {"shape": "Sshape", "shape_tolerance": tol})
        tracker = _track(task, shifted)
        assert tracker.done and tracker.success is expect, tol
    gap = _track(base, shifted).metrics()["reference_gap_rel"]
    assert rel < gap < 0.02 / base.extent
    for tol, expect in ((gap * 1.01, True), (gap * 0.99, False)):
        task = make_task("lasa-arm-v2", "kuka", {"shape": "Sshape", "gap_tolerance": tol})
        assert _track(task, shifted).success is expect, tol


def test_the_original_ds_fails_and_two_taught_episodes_draw_the_shape():
    cfg = {"shape": "CShape", "n_eval_starts": 1, "min_episodes": 1}
    none = run_task("lasa-arm-v2", "kuka", 0, "none", cfg, episodes=1).to_dict()
    assert none["points_kept"] == 0
    assert not none["converged"] and not none["solved"]
    assert none["evaluation_success_rate"] == 0.0
    tol = none["config"]["shape_tolerance"]
    line = none["evaluation"][0]["metrics"]["symmetric_distance_rel"]
    assert line > 2 * tol

    taught = run_task("lasa-arm-v2", "kuka", 0, "perfect", cfg, episodes=2).to_dict()
    first = taught["episodes"][0]
    assert first["interventions"] >= 1 and first["points_added"] > 50
    assert taught["converged"] and taught["solved"]  # measured: 2 episodes, 92 points
    drawn = taught["evaluation"][0]["metrics"]["symmetric_distance_rel"]
    assert drawn < tol < line


def test_training_starts_show_the_most_different_demos_first():
    for seed in range(5):
        task = make_task("lasa-arm-v2", "kuka", {"shape": "Multi_Models_4"})
        rng = np.random.default_rng(seed)
        starts = [task.training_start(rng) for _ in range(7)]
        demos = [task.reference_demo(s) for s in starts]
        assert sorted(demos[:5]) == list(lasa.TRAIN_DEMOS) and demos[5:] == demos[:2]
        # demos 0-3 start in one group, demo 4 in the other: the first two episodes
        # start in different groups
        assert (demos[0] == 4) != (demos[1] == 4)
        for s, d in zip(starts, demos, strict=True):
            gap = np.abs((s - task.demos_world[d, 0]) @ task.basis)
            assert gap.max() <= task.config.train_start_noise + 1e-12


def test_the_loop_runs_min_episodes_before_a_clean_episode_can_end_it():
    # JShape_2 (seed 4): the second episode needs no correction; with the default rule
    # of lasa-arm-v2 (min_episodes) it cannot end the loop before the third
    cfg = {"n_eval_starts": 1, "max_episodes": 3}
    early = run_task("lasa-arm-v2", "kuka", 4, "perfect", {**cfg, "min_episodes": 1}).to_dict()
    assert [e["interventions"] for e in early["episodes"]] == [1, 0]
    assert early["episodes_to_convergence"] == 2
    late = run_task("lasa-arm-v2", "kuka", 4, "perfect", {**cfg, "min_episodes": 3}).to_dict()
    assert [e["interventions"] for e in late["episodes"]][:2] == [1, 0]
    assert len(late["episodes"]) == 3 and late["episodes_to_convergence"] == 3
    assert late["converged"] and late["config"]["min_episodes"] == 3
