"""The scripted teacher at its thresholds: triggers, noise, release, recorded pairs.

No simulation: the teacher is driven with ideal tracking (x += v dt). See docs/testing.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from envs.tasks.base import Intent
from envs.tasks.config import override
from envs.tasks.paths import ReferencePath
from envs.teaching.teacher import ScriptedTeacher

DT = 0.002
LINE = np.stack([np.linspace(0.5, 0.7, 201), np.zeros(201), np.full(201, 0.3)], axis=1)


@pytest.fixture
def config(config):
    """The shared teacher config with 1 cm noise and a late factor of 2."""
    return override(
        config, {"teacher.noise": 0.01, "teacher.late_factor": 2.0, "teacher.late_blend": 0.6}
    )


def teacher(profile, config, seed=0, intent=None):
    t = ScriptedTeacher(profile, config, np.random.default_rng(seed), dt=DT)
    t.begin_episode(Intent(ReferencePath(LINE)) if intent is None else intent)
    return t


def off_path(d):
    return np.array([0.6, d, 0.3])


# ------------------------------------------------------------------ triggers
@pytest.mark.parametrize(
    ("profile", "deviation", "acts"),
    [
        ("perfect", 0.0099, False),
        ("perfect", 0.0101, True),
        ("noisy", 0.0099, False),
        ("noisy", 0.0101, True),
        ("late", 0.0199, False),  # late: 2 x the tolerance
        ("late", 0.0201, True),
    ],
)
def test_deviation_trigger_at_the_tolerance(config, profile, deviation, acts):
    t = teacher(profile, config)
    _, on = t.act(0.0, off_path(deviation), np.zeros(3), np.inf)
    assert on is acts
    assert t.interventions == (1 if acts else 0)


@pytest.mark.parametrize(
    ("profile", "clearance", "acts"),
    [
        ("perfect", 0.0199, True),
        ("perfect", 0.0201, False),
        ("late", 0.0099, True),  # late: the margin divided by the factor
        ("late", 0.0101, False),
    ],
)
def test_contact_trigger_at_the_margin(config, profile, clearance, acts):
    t = teacher(profile, config)
    _, on = t.act(0.0, off_path(0.0), np.zeros(3), clearance)
    assert on is acts
    if acts:
        t.end_episode(0.1)
        assert t.episode_corrections[0].reason == "contact"


def test_late_settings(config):
    late = teacher("late", config)
    assert late.tolerance == pytest.approx(0.02) and late.margin == pytest.approx(0.01)
    assert late.blend == 0.6 and late.noise == 0.0
    perfect = teacher("perfect", config)
    assert (perfect.tolerance, perfect.margin, perfect.blend, perfect.noise) == (
        0.01,
        0.02,
        1.0,
        0.0,
    )
    assert teacher("noisy", config).noise == 0.01


# ------------------------------------------------------------------ noise
@pytest.mark.parametrize("noise", [0.01, 0.002])
def test_noisy_commands_have_the_configured_spread(config, noise):
    config = override(
        config, {"teacher.noise": noise, "teacher.correction_time": 10.0, "teacher.budget": 10.0}
    )
    t = teacher("noisy", config, seed=3)
    x = off_path(0.05)
    speed, look = config.teacher.speed, config.teacher.lookahead
    clean = t._intent.path.pursuit_velocity(x, speed, look)
    dv = []
    for k in range(2000):
        v, on = t.act(k * DT, x, np.zeros(3), np.inf)
        assert on
        dv.append(v - clean)
    dv = np.array(dv)
    assert np.abs(dv.mean(axis=0)).max() < 4 * noise / np.sqrt(2000)
    np.testing.assert_allclose(dv.std(axis=0), noise, rtol=0.08)


def test_noisy_draws_from_the_run_generator(config):
    a = teacher("noisy", config, seed=11)
    v, _ = a.act(0.0, off_path(0.05), np.zeros(3), np.inf)
    rng = np.random.default_rng(11)
    clean = a._intent.path.pursuit_velocity(
        off_path(0.05), config.teacher.speed, config.teacher.lookahead
    )
    np.testing.assert_array_equal(v, clean + rng.normal(0.0, config.teacher.noise, 3))


# ------------------------------------------------------------------ release
def test_release_at_the_end_of_an_open_path(config):
    config = override(config, {"teacher.correction_time": 10.0, "teacher.budget": 10.0})
    t = teacher("perfect", config)
    end = LINE[-1]
    assert t.act(0.0, end + np.array([0.0, 0.011, 0.0]), np.zeros(3), np.inf)[1]
    assert t.act(0.002, end + np.array([0.0, 0.0051, 0.0]), np.zeros(3), np.inf)[1]
    v_policy = np.array([0.01, 0.02, 0.03])
    v, on = t.act(0.004, end + np.array([0.0, 0.0049, 0.0]), v_policy, np.inf)
    assert not on and not t.active
    np.testing.assert_array_equal(v, v_policy)
    (c,) = t.take_finished()
    assert c.start_time == 0.0 and c.duration == pytest.approx(0.004) and c.reason == "deviation"


def test_no_release_at_the_end_of_a_closed_path(config):
    config = override(config, {"teacher.correction_time": 10.0, "teacher.budget": 10.0})
    ring = np.array([[0.6, 0.0, 0.3], [0.6, 0.1, 0.3], [0.5, 0.1, 0.3], [0.5, 0.0, 0.3]])
    t = teacher("perfect", config, intent=Intent(ReferencePath(ring, closed=True)))
    assert t.act(0.0, ring[-1] + np.array([0.0, -0.02, 0.0]), np.zeros(3), np.inf)[1]
    assert t.act(0.002, ring[-1], np.zeros(3), np.inf)[1]
    assert t.active and t.take_finished() == []


@pytest.mark.parametrize("limit", ["correction_time", "budget"])
def test_release_after_the_correction_time_and_within_the_budget(config, limit):
    if limit == "correction_time":
        config = override(config, {"teacher.correction_time": 0.1, "teacher.budget": 10.0})
    else:
        config = override(config, {"teacher.correction_time": 10.0, "teacher.budget": 0.1})
    t = teacher("perfect", config)
    x = off_path(0.05)
    n_on = 0
    for k in range(200):
        _, on = t.act(k * DT, x, np.zeros(3), np.inf)
        if not on:
            break
        n_on += 1
    assert n_on == 50  # 0.1 s of 2 ms steps
    (c,) = t.take_finished()
    assert c.duration == pytest.approx(0.1) and len(c.X) == 5
    if limit == "budget":  # the budget is spent: it never acts again in this episode
        assert not any(t.act(1.0 + k * DT, x, np.zeros(3), 0.0)[1] for k in range(10))
    else:  # it may take over again at once
        assert t.act(1.0, x, np.zeros(3), np.inf)[1]
        assert t.interventions == 2


def test_a_new_episode_resets_the_teacher(config):
    t = teacher("perfect", config)
    for k in range(10):
        t.act(k * DT, off_path(0.05), np.zeros(3), np.inf)
    t.begin_episode(Intent(ReferencePath(LINE)))
    assert t.active is False and t.time_used == 0.0 and t.interventions == 0
    t.end_episode(1.0)
    assert t.take_finished() == [] and t.episode_corrections == []


# ------------------------------------------------------------------ recorded pairs
@pytest.mark.parametrize("profile", ["perfect", "noisy", "late"])
def test_recorded_pairs_are_what_was_commanded(config, profile):
    config = override(config, {"teacher.correction_time": 10.0, "teacher.budget": 10.0})
    t = teacher(profile, config, seed=4)
    x = off_path(0.03)
    v_policy = np.array([0.0, 0.05, 0.0])
    xs, vs = [], []
    for k in range(95):
        v, on = t.act(k * DT, x, v_policy, np.inf)
        assert on
        xs.append(x.copy())
        vs.append(v.copy())
        x = x + v * DT
    t.end_episode(95 * DT)
    (c,) = t.episode_corrections
    assert len(c.X) == 10  # steps 0, 10, ..., 90
    np.testing.assert_array_equal(c.X, np.array(xs)[::10])
    np.testing.assert_array_equal(c.Xdot, np.array(vs)[::10])
    assert c.duration == pytest.approx(95 * DT)
    assert t.time_used == pytest.approx(95 * DT)
    if profile == "late":
        clean = t._intent.path.pursuit_velocity(
            xs[0], config.teacher.speed, config.teacher.lookahead
        )
        np.testing.assert_allclose(vs[0], 0.6 * clean + 0.4 * v_policy, rtol=1e-12)


def test_recording_rate_follows_record_every(config):
    config = override(
        config, {"record_every": 3, "teacher.correction_time": 10.0, "teacher.budget": 10.0}
    )
    t = teacher("perfect", config)
    for k in range(10):
        t.act(k * DT, off_path(0.05), np.zeros(3), np.inf)
    t.end_episode(10 * DT)
    assert len(t.episode_corrections[0].X) == 4  # steps 0, 3, 6, 9


def test_unknown_profile_lists_the_profiles(config):
    from envs.exceptions import UnknownNameError

    with pytest.raises(UnknownNameError, match=r"available: perfect, noisy, late, none$"):
        ScriptedTeacher("lazy", config, np.random.default_rng(0))


def test_state_before_the_first_episode(config):
    t = ScriptedTeacher("perfect", config, np.random.default_rng(0), dt=DT)
    assert t.active is False and t.time_used == 0.0 and t.interventions == 0
    assert t.episode_corrections == [] and t.take_finished() == []
    v = np.array([0.1, 0.0, 0.0])
    out, on = t.act(0.0, off_path(0.05), v, 0.0)  # no intent yet: never acts
    assert on is False and out is v
    t.end_episode(1.0)
    assert t.take_finished() == []


def test_correction_time_counts_from_the_takeover(config):
    config = override(config, {"teacher.correction_time": 0.1, "teacher.budget": 10.0})
    t = teacher("perfect", config)
    x = off_path(0.05)
    assert not t.act(0.9, off_path(0.0), np.zeros(3), np.inf)[1]
    on = [t.act(1.0 + k * DT, x, np.zeros(3), np.inf)[1] for k in range(51)]
    assert all(on[:50]) and not on[50]  # from t = 1.0 s to 1.1 s
    assert t.active is False
    (c,) = t.take_finished()
    assert c.start_time == 1.0 and c.duration == pytest.approx(0.1)


def test_exact_contact_margin_does_not_trigger(config):
    t = teacher("perfect", config)
    assert not t.act(0.0, off_path(0.0), np.zeros(3), 0.02)[1]


@pytest.mark.parametrize("profile", ["perfect", "late"])
def test_profiles_without_noise_leave_the_generator_alone(config, profile):
    rng = np.random.default_rng(9)
    t = ScriptedTeacher(profile, config, rng, dt=DT)
    t.begin_episode(Intent(ReferencePath(LINE)))
    for k in range(20):
        assert t.act(k * DT, off_path(0.05), np.zeros(3), np.inf)[1]
    assert rng.random() == np.random.default_rng(9).random()
