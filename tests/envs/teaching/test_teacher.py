"""Tests of the scripted teacher (profiles, triggers, bounded corrections, recording)."""

from __future__ import annotations

import numpy as np
import pytest

from envs.exceptions import UnknownNameError
from envs.tasks.base import Intent
from envs.tasks.config import override
from envs.tasks.paths import ReferencePath
from envs.teaching.teacher import PROFILES, ScriptedTeacher

DT = 0.002


def drive(teacher, x0, v_policy, steps, clearance=np.inf):
    """Integrate the commands (ideal tracking); return positions and the active flags."""
    x = np.array(x0, dtype=float)
    xs, active = [], []
    for k in range(steps):
        v, on = teacher.act(k * DT, x, v_policy, clearance)
        x = x + v * DT
        xs.append(x.copy())
        active.append(on)
    return np.array(xs), np.array(active)


def test_profiles_and_unknown_profile(config):
    assert set(PROFILES) == {"perfect", "noisy", "late", "none"}
    with pytest.raises(UnknownNameError, match="perfect"):
        ScriptedTeacher("lazy", config, np.random.default_rng(0))


def test_none_never_intervenes(config, intent):
    t = ScriptedTeacher("none", config, np.random.default_rng(0))
    t.begin_episode(intent)
    v = np.array([0.0, 0.1, 0.0])
    _, active = drive(t, [0.55, 0.05, 0.3], v, 200, clearance=0.0)
    assert not active.any()
    assert t.take_finished() == []


def test_perfect_takes_over_beyond_the_tolerance_and_drives_back(config, intent):
    config = override(config, {"teacher.correction_time": 2.0, "teacher.budget": 3.0})
    t = ScriptedTeacher("perfect", config, np.random.default_rng(0))
    t.begin_episode(intent)
    v_away = np.array([0.0, 0.1, 0.0])  # the policy drifts off the path
    on_path = [0.55, 0.005, 0.3]
    _, active = drive(t, on_path, v_away, 30)
    assert not active[0]  # within tolerance: no intervention
    assert active[-1]  # 5 mm + 30 steps * 0.2 mm > 1 cm: it took over
    xs, active = drive(t, [0.56, 0.03, 0.3], v_away, 400)
    assert active.all()
    assert abs(xs[-1, 1]) < 0.005  # back on the path
    assert xs[-1, 0] > 0.56  # and moving along it


def test_corrections_are_bounded_and_recorded(config, intent):
    t = ScriptedTeacher("perfect", config, np.random.default_rng(0))
    t.begin_episode(intent)
    v_away = np.array([0.0, 0.2, 0.0])
    _, active = drive(t, [0.52, 0.05, 0.3], v_away, 1000)
    t.end_episode(1000 * DT)
    corrections = t.episode_corrections
    assert corrections, "the teacher never intervened"
    for c in corrections:
        assert c.duration <= config.teacher.correction_time + 1e-9
        assert c.X.shape == c.Xdot.shape and c.X.shape[1] == 3
        steps = round(c.duration / DT)
        assert len(c.X) == -(-steps // config.record_every)  # one pair every 10 steps
    assert t.time_used <= config.teacher.budget + DT
    assert active.sum() * DT == pytest.approx(t.time_used)
    assert len(t.take_finished()) == len(corrections)
    assert t.take_finished() == []


def test_contact_imminent_triggers(config, intent):
    t = ScriptedTeacher("perfect", config, np.random.default_rng(0))
    t.begin_episode(intent)
    _, on = t.act(0.0, np.array([0.55, 0.0, 0.3]), np.array([0.1, 0.0, 0.0]), 0.01)
    assert on
    t.end_episode(0.1)
    assert t.episode_corrections[0].reason == "contact"


def test_late_waits_longer_and_corrects_partially(config, intent):
    x = np.array([0.55, 0.015, 0.3])  # 1.5 tolerances off
    v_policy = np.array([0.0, 0.1, 0.0])
    perfect = ScriptedTeacher("perfect", config, np.random.default_rng(0))
    late = ScriptedTeacher("late", config, np.random.default_rng(0))
    for t in (perfect, late):
        t.begin_episode(intent)
    v_p, on_p = perfect.act(0.0, x, v_policy, np.inf)
    _, on_l = late.act(0.0, x, v_policy, np.inf)
    assert on_p and not on_l
    far = np.array([0.55, 0.025, 0.3])
    v_l, on_l = late.act(0.0, far, v_policy, np.inf)
    assert on_l
    v_full = intent.path.pursuit_velocity(far, config.teacher.speed, config.teacher.lookahead)
    b = config.teacher.late_blend
    np.testing.assert_allclose(v_l, b * v_full + (1 - b) * v_policy)
    del v_p


def test_noisy_is_reproducible_from_the_seed(config, intent):
    out = []
    for seed in (5, 5, 6):
        t = ScriptedTeacher("noisy", config, np.random.default_rng(seed))
        t.begin_episode(intent)
        xs, _ = drive(t, [0.55, 0.03, 0.3], np.zeros(3), 50)
        out.append(xs)
    np.testing.assert_array_equal(out[0], out[1])
    assert not np.array_equal(out[0], out[2])
    perfect = ScriptedTeacher("perfect", config, np.random.default_rng(5))
    perfect.begin_episode(intent)
    xs, _ = drive(perfect, [0.55, 0.03, 0.3], np.zeros(3), 50)
    assert not np.allclose(xs, out[0])


def test_engagement_time_delays_the_deviation_check(config):
    pts = np.stack([np.linspace(0.5, 0.7, 50), np.zeros(50), np.full(50, 0.3)], axis=1)
    intent = Intent(ReferencePath(pts), engage_after=1.0)
    t = ScriptedTeacher("perfect", config, np.random.default_rng(0))
    t.begin_episode(intent)
    far = np.array([0.55, 0.05, 0.3])
    assert not t.act(0.5, far, np.zeros(3), np.inf)[1]
    assert t.act(1.0, far, np.zeros(3), np.inf)[1]
