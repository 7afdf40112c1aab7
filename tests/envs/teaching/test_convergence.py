"""The loop's stopping rule, the converged/solved fields and the v1 bug variants.

The bug variants (wall near the target) take 25-50 s each and run with ``-m slow``.
"""

from __future__ import annotations

import numpy as np
import pytest

from envs.exceptions import ConfigError
from envs.tasks.paths import densify
from envs.tasks.registry import make_task
from envs.teaching.loop import SOLVED_EVALUATION_RATE, converged_episode, run_task


def _episode(success, interventions, unabsorbed):
    return {
        "success": success,
        "interventions": interventions,
        "unabsorbed_corrections": unabsorbed,
    }


def test_an_episode_converges_when_it_succeeds_and_leaves_the_model_unchanged():
    assert converged_episode(_episode(True, 0, 0))
    assert converged_episode(_episode(True, 2, 2))  # only corrections that added nothing
    assert not converged_episode(_episode(True, 2, 1))  # one correction was learned
    assert not converged_episode(_episode(False, 0, 0))
    assert not converged_episode(_episode(False, 1, 1))


def test_densify_splits_long_segments_only():
    dense = np.linspace([0, 0, 0], [0.01, 0, 0], 11)
    assert densify(dense, 0.002) is not None
    assert np.array_equal(densify(dense, 0.002), dense)
    drop = np.array([[0, 0, 0.3], [0, 0, 0.18]])
    out = densify(drop, 0.002)
    assert np.linalg.norm(np.diff(out, axis=0), axis=1).max() <= 0.002 + 1e-12
    assert np.array_equal(out[0], drop[0]) and np.array_equal(out[-1], drop[-1])


def test_the_intent_near_the_target_has_no_long_segment():
    task = make_task("reach-obstacle-v1", "wam", {"obstacle_fraction": 0.7})
    path = task.intent(np.array(task.config.train_start_center)).path
    steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert steps.max() <= 0.002 + 1e-12
    assert path.points[:, 2].max() > task.top  # still over the wall
    assert np.allclose(path.end, task.target)


@pytest.mark.parametrize(
    "where", [{"obstacle_pos": [0.68, 0.0, 0.135]}, {"obstacle_pos": [0.58, -0.10, 0.135]}]
)
def test_a_target_the_flange_cannot_reach_is_refused(where):
    with pytest.raises(ConfigError, match="cm clear of it"):
        make_task("reach-obstacle-v1", "wam", where)


def test_a_polish_pattern_faster_than_the_model_can_follow_is_refused():
    with pytest.raises(ConfigError, match="kappa_max"):
        make_task("polish-v1", "kuka", {"pattern_semi_axes": [0.03, 0.02]})
    make_task("polish-v1", "kuka", {"pattern_semi_axes": [0.03, 0.02], "teacher.speed": 0.08})


@pytest.mark.slow
@pytest.mark.parametrize(
    ("arm", "overrides"),
    [
        ("wam", {"obstacle_fraction": 0.70}),
        ("kuka", {"obstacle_fraction": 0.70}),
        ("kuka", {"obstacle_fraction": 0.65}),
    ],
)
def test_the_perfect_teacher_solves_the_wall_near_the_target(arm, overrides):
    r = run_task("reach-obstacle-v1", arm, 0, "perfect", overrides).to_dict()
    assert r["converged"] and r["solved"] and "success" not in r
    assert r["evaluation_success_rate"] == 1.0
    assert r["episodes_to_convergence"] <= 3
    # the near-target corrections added nothing and were counted, not waited for
    assert r["unabsorbed_corrections"] >= 1
    assert r["points_kept"] < 100


@pytest.mark.slow
def test_converged_is_not_solved_when_the_evaluation_fails():
    # v1's 4 cm lengthscale on a v2 geometry: the loop converges from the training box,
    # the evaluation starts 5 cm outside it partly run into the wall
    r = run_task("reach-obstacle-v2", "wam", 0, "perfect", {"gpmds.lengthscale": 0.04}).to_dict()
    assert r["converged"]
    assert r["evaluation_success_rate"] < SOLVED_EVALUATION_RATE
    assert not r["solved"]
