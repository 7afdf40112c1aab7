"""reach-obstacle-v2: geometry drawn per seed, feasible on both arms, blocking the straight DS."""

from __future__ import annotations

import numpy as np
import pytest

from envs.exceptions import ConfigError
from envs.robot.controller import WORKSPACES
from envs.tasks.base import FLANGE_RADIUS
from envs.tasks.reach_obstacle_v2 import (
    default_config,
    draw_geometry,
    segment_hits_box,
)
from envs.tasks.registry import make_task


def test_segment_box_test_on_known_cases():
    c, h, r = np.zeros(3), np.array([0.02, 0.08, 0.1]), np.eye(3)
    assert segment_hits_box(np.array([-1, 0, 0.0]), np.array([1, 0, 0.0]), c, h, r)
    assert not segment_hits_box(np.array([-1, 0, 0.11]), np.array([1, 0, 0.11]), c, h, r)
    assert not segment_hits_box(np.array([-1, 0, 0.0]), np.array([-0.03, 0, 0.0]), c, h, r)
    turned = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # 90 deg: width along x now
    assert segment_hits_box(np.array([0.07, -1, 0]), np.array([0.07, 1, 0]), c, h, turned)
    assert not segment_hits_box(np.array([0.07, -1, 0]), np.array([0.07, 1, 0]), c, h, r)


def test_the_straight_ds_meets_the_wall_from_every_start_in_200_draws():
    c = default_config()
    blocked = 0
    for seed in range(200):
        g = draw_geometry(c, seed)
        blocked += all(
            segment_hits_box(s, g.target, g.wall_center, g.wall_half, g.rotation)
            for s in g.straight_starts()
        )
    assert blocked >= 190  # >= 95 % (measured: 200 of 200)


def test_draws_are_feasible_on_both_arms_and_inside_the_ranges():
    c = default_config()
    for seed in range(50):
        g = draw_geometry(c, seed)
        pts = np.vstack([g.straight_starts(), g.target])
        for ws in WORKSPACES.values():
            assert ws.contains(pts).all()
        for key, value in (("target_x", g.target[0]), ("start_z", g.start_center[2])):
            lo, hi = getattr(c, key)
            assert lo <= value <= hi
        assert c.start_half_size[0] <= g.start_half_size <= c.start_half_size[1]
        assert c.wall_half_width[0] <= g.wall_half[1] <= c.wall_half_width[1]
        local = (g.straight_starts() - g.wall_center) @ g.rotation
        gap = np.linalg.norm(np.maximum(np.abs(local) - g.wall_half, 0), axis=1)
        assert gap.min() >= FLANGE_RADIUS
        # evaluation starts at least eval_offset outside the training box (max norm)
        outside = np.abs(g.eval_starts - g.start_center).max(axis=1) - g.start_half_size
        assert outside.min() >= c.eval_offset - 1e-12


def test_geometry_depends_on_the_seed_only():
    a = make_task("reach-obstacle-v2", "wam", seed=3)
    b = make_task("reach-obstacle-v2", "kuka", seed=3)
    other = make_task("reach-obstacle-v2", "wam", seed=4)
    assert a.geometry() == b.geometry()
    assert a.geometry()["target"] != other.geometry()["target"]
    fixed = make_task("reach-obstacle-v2", "wam", {"geometry_seed": 3}, seed=9)
    assert fixed.geometry()["obstacles"] == a.geometry()["obstacles"]
    assert np.array_equal(fixed.eval_starts(), a.eval_starts())
    rng = np.random.default_rng(0)
    x = a.training_start(rng)
    assert np.all(np.abs(x - a.drawn.start_center) <= a.drawn.start_half_size)


def test_bad_ranges_are_refused():
    with pytest.raises(ConfigError, match="low <= high"):
        make_task("reach-obstacle-v2", config={"target_x": [0.7, 0.6]})
    with pytest.raises(ConfigError, match="wall_fraction"):
        make_task("reach-obstacle-v2", config={"wall_fraction": [0.0, 0.5]})
    with pytest.raises(ConfigError, match="no feasible"):  # targets outside both boxes
        make_task("reach-obstacle-v2", config={"target_x": [0.9, 0.95], "max_draws": 5})
