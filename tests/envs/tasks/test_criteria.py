"""Success criteria and episode rules at their thresholds, without simulation.

The trackers are fed synthetic trajectories built to sit just inside or just outside each
tolerance; the episode rules (contact, stall, time limit) are the pure functions
:class:`envs.tasks.env.TaskEnv` applies after each step. See docs/testing.md.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from envs.exceptions import ConfigError
from envs.tasks.base import FLANGE_RADIUS, Intent
from envs.tasks.env import arm_obstacle_contact, episode_end, may_stall, slow_time
from envs.tasks.lasa_arm_v1 import LasaTracker
from envs.tasks.paths import ReferencePath
from envs.tasks.polish_v1 import PolishTracker
from envs.tasks.reach_obstacle_v1 import ReachTracker
from envs.tasks.registry import make_task

DT = 0.002
POLISH_DT = 0.005  # polish trajectories are sampled coarser: the criteria hold at any rate


# ------------------------------------------------------------------ the v1 definitions
def test_versioned_criteria_are_the_documented_ones():
    """The numbers that define the v1 tasks (docs/tasks.md); a change needs a v2."""
    reach = make_task("reach-obstacle-v1").config
    assert (reach.time_limit, reach.success_tolerance) == (8.0, 0.01)
    polish = make_task("polish-v1").config
    assert (polish.time_limit, polish.transient_time, polish.n_cycles) == (24.0, 3.0, 5)
    assert (polish.cycle_tolerance, polish.height_tolerance, polish.period_tolerance) == (
        0.01,
        0.003,
        0.1,
    )
    lasa = make_task("lasa-arm-v1").config
    assert (lasa.time_limit, lasa.success_tolerance, lasa.path_tolerance) == (15.0, 0.01, 0.015)
    for c in (reach, polish, lasa):
        assert (c.stall_speed, c.stall_time) == (0.002, 1.0)
    assert FLANGE_RADIUS == 0.05


# ------------------------------------------------------------------ reach
@pytest.mark.parametrize(("distance", "reached"), [(0.0099, True), (0.0101, False)])
def test_reach_tolerance(distance, reached):
    task = make_task("reach-obstacle-v1")
    tr = task.tracker(np.zeros(3))
    x = task.target + np.array([0.0, distance, 0.0])
    tr.update(1.25, x + np.array([0.0, 0.05, 0.0]), np.zeros(3), False)
    assert not tr.done
    tr.update(1.5, x, np.zeros(3), False)
    assert tr.success is reached and tr.done is reached
    assert tr.time_to_target == (1.5 if reached else None)
    m = tr.metrics()
    assert m["final_distance_m"] == pytest.approx(distance, rel=1e-9)
    assert m["path_length_m"] == pytest.approx(0.05, rel=1e-9)
    assert m["contact"] is False


def test_reach_contact_ends_the_episode_as_failed_even_at_the_target():
    tr = ReachTracker(np.zeros(3), 0.01)
    tr.update(0.1, np.zeros(3), np.zeros(3), True)
    assert tr.done and not tr.success and tr.failure == "contact"
    assert tr.metrics()["contact"] is True and tr.time_to_target is None


def test_reach_tracker_state_and_exact_tolerance():
    tr = ReachTracker(np.zeros(3), 0.5)
    assert (tr.success, tr.done, tr.failure, tr.contact_steps) == (False, False, "", 0)
    assert tr.metrics() == {
        "final_distance_m": math.inf,
        "time_to_target_s": None,
        "contact": False,
        "path_length_m": 0.0,
    }
    for k, x in enumerate(([3.0, 0, 0], [3.0, 4.0, 0], [0.0, 4.0, 0], [0.5, 0, 0])):
        tr.update(0.1 * k, np.array(x), np.zeros(3), False)
    assert tr.metrics()["path_length_m"] == pytest.approx(4.0 + 3.0 + math.hypot(0.5, 4.0))
    assert tr.final_distance == 0.5 and not tr.success  # exactly at the tolerance: not yet
    tr.update(0.5, np.array([0.0, 0.0, 0.0]), np.zeros(3), True)
    tr.update(0.6, np.array([0.0, 0.0, 0.0]), np.zeros(3), True)
    assert tr.contact_steps == 2 and not tr.success


# ------------------------------------------------------------------ polish
def _feed(tracker, fn, duration, dt=POLISH_DT):
    t = 0.0
    while t < duration and not tracker.done:
        t += dt
        tracker.update(t, fn(t), np.zeros(3), False)
    return t


def _ellipse(task, period, dz=0.0, shift=0.0, direction=1):
    a, b = task.config.pattern_semi_axes
    c = task.attractor
    e1, e2 = task.axes

    def fn(t):
        phi = direction * 2 * math.pi * t / period
        return c + (a * math.cos(phi) + shift) * e1 + b * math.sin(phi) * e2 + dz * np.eye(3)[2]

    return fn


@pytest.fixture(scope="module")
def polish():
    return make_task("polish-v1")


@pytest.mark.parametrize(("dz", "good"), [(0.0028, True), (-0.0028, True), (0.0032, False)])
def test_polish_height_tolerance(polish, dz, good):
    tr = PolishTracker(polish)
    _feed(tr, _ellipse(polish, 2.5, dz=dz), 30.0)
    assert tr.success is good
    assert len(tr.cycles) >= 5
    assert tr.cycles[0]["max_height_error_m"] == pytest.approx(abs(dz), rel=1e-9)
    assert abs(dz) <= tr.cycles[0]["max_error_m"] <= math.hypot(abs(dz), 5e-4)


@pytest.mark.parametrize(("shift", "good"), [(0.0095, True), (-0.0095, True), (0.0106, False)])
def test_polish_cycle_tolerance(polish, shift, good):
    tr = PolishTracker(polish)
    _feed(tr, _ellipse(polish, 2.5, shift=shift), 30.0)
    assert tr.success is good
    err = tr.cycles[0]["max_error_m"]
    assert abs(shift) - 1e-4 <= err <= abs(shift) + 5e-4


def _alternating(task, periods, dz=0.0):
    """Still at phase 0 until the transient ends, then cycles of the pattern whose
    periods follow ``periods`` round and round (cycle starts aligned with the tracker's)."""
    a, b = task.config.pattern_semi_axes
    c = task.attractor
    t0 = task.config.transient_time
    lengths = np.tile(periods, 40)
    ends = t0 + np.cumsum(lengths)

    def fn(t):
        if t <= t0:
            phi = 0.0
        else:
            k = int(np.searchsorted(ends, t, side="right"))
            frac = (t - (ends[k] - lengths[k])) / lengths[k]
            phi = 2 * math.pi * (k + frac)
        return c + np.array([a * math.cos(phi), b * math.sin(phi), dz])

    return fn


@pytest.mark.parametrize(("spread", "good"), [(0.08, True), (0.12, False), (0.19, False)])
def test_polish_period_spread_tolerance(polish, spread, good):
    mean = 2.5
    periods = [mean * (1 - spread / 2), mean * (1 + spread / 2)]
    tr = PolishTracker(polish)
    _feed(tr, _alternating(polish, periods), 40.0)
    assert len(tr.cycles) >= 5
    assert tr.success is good
    if good:
        assert tr.metrics()["period_spread"] == pytest.approx(spread, abs=0.01)


def test_polish_counts_only_cycles_in_the_pattern_direction(polish):
    a, b = polish.config.pattern_semi_axes
    c = polish.attractor
    back = PolishTracker(polish)
    _feed(back, _ellipse(polish, 2.5, direction=-1), 30.0)  # clockwise: wrong way round
    assert back.cycles == [] and not back.success
    swing = PolishTracker(polish)

    def to_and_fro(t):  # the phase swings over 3/4 of a turn and back, again and again
        phi = 0.75 * math.pi * (1 - math.cos(2 * math.pi * t / 2.0))
        return c + np.array([a * math.cos(phi), b * math.sin(phi), 0.0])

    _feed(swing, to_and_fro, 30.0)
    assert swing.cycles == [] and not swing.success


def test_polish_clockwise_pattern_counts_clockwise_cycles():
    task = make_task("polish-v1", config={"pattern_direction": -1})
    good = PolishTracker(task)
    _feed(good, _ellipse(task, 2.5, direction=-1), 30.0)
    assert good.success and len(good.cycles) == 5
    wrong = PolishTracker(task)
    _feed(wrong, _ellipse(task, 2.5), 30.0)
    assert wrong.cycles == []


def test_polish_cycles_before_the_transient_do_not_count(polish):
    tr = PolishTracker(polish)
    t = _feed(tr, _ellipse(polish, 2.5), 30.0)
    assert tr.success and len(tr.cycles) == 5
    # the first counted cycle starts at the transient time, so success comes 5 periods later
    assert t == pytest.approx(3.0 + 5 * 2.5, abs=0.05)
    assert tr.metrics()["good_cycles_in_a_row"] == 5
    assert tr.metrics()["period_s"] == pytest.approx(2.5, abs=0.01)


def test_polish_a_bad_cycle_restarts_the_run(polish):
    good = _ellipse(polish, 2.5)
    high = _ellipse(polish, 2.5, dz=0.005)
    tr = PolishTracker(polish)
    # cycle 3 (after the transient at 3 s) is lifted off the surface
    _feed(tr, lambda t: high(t) if 8.0 < t < 10.5 else good(t), 40.0)
    assert tr.success
    assert len(tr.cycles) >= 7
    assert tr.success_run == tr.cycles[-5:]
    assert all(cy["max_height_error_m"] < 0.003 for cy in tr.success_run)


POLISH_KEYS = {
    "cycles",
    "good_cycles_in_a_row",
    "period_s",
    "period_spread",
    "max_error_m",
    "max_height_error_m",
}


def test_polish_tracker_state_and_metrics(polish):
    tr = PolishTracker(polish)
    assert (tr.success, tr.done, tr.failure, tr.success_run) == (False, False, "", [])
    assert tr.metrics() == dict.fromkeys(POLISH_KEYS, None) | {
        "cycles": 0,
        "good_cycles_in_a_row": 0,
    }
    # 8 cycles, the 4th lifted off the surface: 4 good ones since, no success
    good = _ellipse(polish, 2.5, dz=0.0028)
    high = _ellipse(polish, 2.5, dz=0.004)
    lifted = (3.0 + 3 * 2.5 + 0.5, 3.0 + 4 * 2.5 - 0.5)
    _feed(tr, lambda t: high(t) if lifted[0] < t < lifted[1] else good(t), 3.0 + 8 * 2.5 + 0.1)
    assert not tr.success and len(tr.cycles) == 8 and len(tr.run) == 4
    m = tr.metrics()
    assert set(m) == POLISH_KEYS
    last = tr.cycles[-5:]
    periods = [cy["period_s"] for cy in last]
    assert m["cycles"] == 8 and m["good_cycles_in_a_row"] == 4
    assert m["period_s"] == pytest.approx(np.mean(periods), rel=1e-12)
    assert m["period_spread"] == pytest.approx(
        (max(periods) - min(periods)) / np.mean(periods), rel=1e-9
    )
    assert m["max_height_error_m"] == pytest.approx(0.004, rel=1e-9)
    assert m["max_error_m"] == max(cy["max_error_m"] for cy in last)
    # the error combines the distance in the plane and the height
    assert tr.cycles[0]["max_error_m"] >= 0.0028


def test_polish_first_cycle_starts_at_the_transient_time(polish):
    tr = PolishTracker(polish)
    fn = _ellipse(polish, 2.0)
    times = [0.0, 1.0, 2.0, 3.0] + [3.0 + 0.01 * k for k in range(1, 1201)]
    for t in times:
        tr.update(t, fn(t - 3.0), np.zeros(3), False)
        if tr.done:
            break
    # the phase at t = 3 s is 0; one turn takes 2 s, reached at the sample t = 5 s
    assert tr.cycles[0]["period_s"] == pytest.approx(2.0, abs=0.0101)
    assert tr.success and tr.cycles[0]["period_s"] >= 2.0 - 1e-9


# ------------------------------------------------------------------ lasa-arm
@pytest.fixture(scope="module")
def lasa():
    return make_task("lasa-arm-v1")


def _lasa_feed(task, path, start=None):
    tr = task.tracker(path[0] if start is None else start)
    for k, x in enumerate(path):
        tr.update(k * DT, x, np.zeros(3), False)
        if tr.done:
            break
    return tr


def test_lasa_demo_itself_succeeds(lasa):
    demo = lasa.demos_world[5]
    tr = _lasa_feed(lasa, demo)
    assert tr.done and tr.success and tr.failure == ""
    assert tr.mrd is not None and tr.mrd < 1e-3
    assert tr.final_distance < lasa.config.success_tolerance


def _offset_demo(task, offset):
    """Demo 5 pushed off the plane by ``offset``, then straight to the attractor."""
    normal = np.cross(task.basis[:, 0], task.basis[:, 1])
    demo = task.demos_world[5]
    far = demo[:-50] + offset * normal
    end = np.linspace(far[-1], task.attractor, 30)
    return np.vstack([far, end])


@pytest.mark.parametrize(("offset", "good"), [(0.012, True), (0.018, False)])
def test_lasa_path_tolerance(lasa, offset, good):
    path = _offset_demo(lasa, offset)
    tr = _lasa_feed(lasa, path)
    assert tr.done
    from lmds.metrics import mean_reference_distance

    expected = mean_reference_distance(np.array(tr.path), lasa.demo_points)
    assert tr.mrd == pytest.approx(expected, rel=1e-12)
    assert abs(tr.mrd - lasa.config.path_tolerance) > 0.001  # clear of the threshold
    assert tr.success is good
    assert tr.failure == ("" if good else "path too far from the demonstrations")


@pytest.mark.parametrize(("distance", "converged"), [(0.0098, True), (0.0102, False)])
def test_lasa_convergence_tolerance(lasa, distance, converged):
    demo = lasa.demos_world[5]
    # stop short of the attractor, ``distance`` from it along the last approach direction
    u = demo[-200] - lasa.attractor
    u /= np.linalg.norm(u)
    d = np.linalg.norm(demo - lasa.attractor, axis=1)
    keep = demo[d > 0.02]
    path = np.vstack([keep, np.linspace(keep[-1], lasa.attractor + distance * u, 20)])
    path = np.vstack([path, np.repeat(path[-1:], 50, axis=0)])
    tr = _lasa_feed(lasa, path)
    assert tr.done is converged and tr.success is converged
    assert tr.final_distance == pytest.approx(distance, rel=1e-9)
    if not converged:
        m = tr.metrics()  # scored on demand at the end of an episode
        assert m["mean_reference_distance_m"] is not None and m["dtw_m"] is not None


def test_lasa_samples_every_fifth_step_and_the_last(lasa):
    demo = lasa.demos_world[5]
    tr = _lasa_feed(lasa, demo[:103], start=demo[0])
    assert len(tr.path) == 21  # steps 0, 5, ..., 100
    np.testing.assert_array_equal(tr.path[1], demo[5])
    tr = _lasa_feed(lasa, demo)
    d = np.linalg.norm(demo - lasa.attractor, axis=1)
    first = int(np.argmax(d < lasa.config.success_tolerance))  # the step that converged
    assert tr.done
    np.testing.assert_array_equal(tr.path[-1], demo[first])
    assert len(tr.path) == first // 5 + 2


def _fake_lasa(tolerance=0.5, path_tolerance=0.1):
    demo = np.stack([np.linspace(2.0, 0.0, 50), np.zeros(50), np.zeros(50)], axis=1)
    cfg = SimpleNamespace(success_tolerance=tolerance, path_tolerance=path_tolerance)
    return SimpleNamespace(attractor=np.zeros(3), config=cfg, demo_points=demo), demo


def test_lasa_tracker_state_and_exact_tolerances():
    task, demo = _fake_lasa()
    tr = LasaTracker(task, demo)
    assert (tr.success, tr.done, tr.failure) == (False, False, "")
    assert tr.metrics() == {
        "final_distance_m": math.inf,
        "mean_reference_distance_m": None,
        "dtw_m": None,
    }
    tr.update(0.0, np.array([0.5, 0.0, 0.0]), np.zeros(3), False)  # exactly at the tolerance
    assert not tr.done and tr.final_distance == 0.5
    # a first step already converged: the path is that point twice, and it is scored
    tr = LasaTracker(task, demo)
    tr.update(0.0, np.array([0.25, 0.3, 0.0]), np.zeros(3), False)
    assert tr.done and len(tr.path) == 2
    assert tr.mrd == pytest.approx(0.3, rel=1e-3) and not tr.success  # 0.3 > 0.1
    # a path exactly at the path tolerance succeeds
    path = [np.array([x, 0.05, 0.0]) for x in np.linspace(2.0, 0.2, 200)]
    probe = LasaTracker(task, demo)
    for k, x in enumerate(path):
        probe.update(k * DT, x, np.zeros(3), False)
    mrd = probe.mrd
    task.config.path_tolerance = mrd
    exact = LasaTracker(task, demo)
    for k, x in enumerate(path):
        exact.update(k * DT, x, np.zeros(3), False)
    assert exact.done and exact.mrd == mrd and exact.success


# ------------------------------------------------------------------ contact
def test_contact_is_found_in_either_geom_order():
    is_arm = np.array([False, True, True, False, False])
    is_obs = np.array([False, False, False, True, False])
    assert arm_obstacle_contact(np.array([[1, 3]]), is_arm, is_obs)
    assert arm_obstacle_contact(np.array([[3, 2]]), is_arm, is_obs)
    assert arm_obstacle_contact(np.array([[0, 4], [4, 1], [3, 1]]), is_arm, is_obs)
    # arm-arm, arm-table, obstacle-table: not a collision
    assert not arm_obstacle_contact(np.array([[1, 2], [2, 4], [4, 3], [3, 0]]), is_arm, is_obs)
    assert not arm_obstacle_contact(np.zeros((0, 2), dtype=int), is_arm, is_obs)
    assert not arm_obstacle_contact([], is_arm, is_obs)  # no contacts as a plain list
    assert arm_obstacle_contact([3, 1], is_arm, is_obs)  # one pair, flat


XML = """
<mujoco>
  <worldbody>
    <body><joint type="slide"/><geom name="{first}" type="box" size="0.1 0.1 0.1"/></body>
    <body pos="0.15 0 0"><joint type="slide"/>
      <geom name="{second}" type="box" size="0.1 0.1 0.1"/></body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("arm_first", [True, False])
def test_contact_between_real_mujoco_geoms_in_both_orders(arm_first):
    first, second = ("arm", "wall") if arm_first else ("wall", "arm")
    model = mujoco.MjModel.from_xml_string(XML.format(first=first, second=second))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon > 0
    is_arm = np.zeros(model.ngeom, dtype=bool)
    is_obs = np.zeros(model.ngeom, dtype=bool)
    is_arm[model.geom("arm").id] = True
    is_obs[model.geom("wall").id] = True
    pairs = data.contact.geom[: data.ncon]
    arm_col = 0 if arm_first else 1
    assert np.all(pairs[:, arm_col] == model.geom("arm").id)  # the order the geoms come in
    assert arm_obstacle_contact(pairs, is_arm, is_obs)
    assert not arm_obstacle_contact(pairs, is_arm, np.zeros(model.ngeom, dtype=bool))


# ------------------------------------------------------------------ episode rules
def _tracker(done=False, success=False, failure=""):
    return SimpleNamespace(done=done, success=success, failure=failure)


CFG = SimpleNamespace(stall_time=1.0, time_limit=8.0)


def test_episode_ends_on_the_tracker_first():
    assert episode_end(_tracker(True, True), 0.1, 5.0, CFG, lambda: True) == (True, "")
    stale = _tracker(True, True, "contact")  # success wins over a failure note
    assert episode_end(stale, 0.1, 0.0, CFG, lambda: True) == (True, "")
    assert episode_end(_tracker(True, False, "contact"), 0.1, 0.0, CFG, lambda: True) == (
        True,
        "contact",
    )
    no_reason = SimpleNamespace(done=True, success=False)
    assert episode_end(no_reason, 0.1, 0.0, CFG, lambda: True) == (True, "failed")


def test_stall_rule():
    calls = []

    def allowed():
        calls.append(1)
        return True

    assert episode_end(_tracker(), 2.0, 1.0, CFG, allowed) == (True, "stalled")
    assert episode_end(_tracker(), 2.0, 0.998, CFG, allowed) == (False, "")
    assert len(calls) == 1  # only asked once slow for stall_time
    assert episode_end(_tracker(), 2.0, 1.5, CFG, lambda: False) == (False, "")


def test_time_limit_rule():
    assert episode_end(_tracker(), 8.0, 0.0, CFG, lambda: True) == (True, "time limit")
    assert episode_end(_tracker(), 8.0 - 1e-10, 0.0, CFG, lambda: True) == (True, "time limit")
    assert episode_end(_tracker(), 8.0 - 1e-9, 0.0, CFG, lambda: True) == (True, "time limit")
    assert episode_end(_tracker(), 8.0 - 0.002, 0.0, CFG, lambda: True) == (False, "")
    assert episode_end(_tracker(success=True), 8.0, 0.0, CFG, lambda: True) == (True, "")
    assert episode_end(_tracker(), 16.0, 0.0, CFG, lambda: True)[0]


def test_slow_time_accumulates_below_the_stall_speed_only():
    assert slow_time(0.5, np.array([0.0, 0.0019, 0.0]), DT, 0.002) == pytest.approx(0.502)
    assert slow_time(0.5, np.array([0.0, 0.0021, 0.0]), DT, 0.002) == 0.0
    assert slow_time(0.5, np.array([0.0, 0.002, 0.0]), DT, 0.002) == 0.0  # at the threshold
    assert slow_time(0.0, np.array([0.0012, 0.0012, 0.0012]), DT, 0.002) == 0.0  # |v| = 0.00208
    assert slow_time(0.0, np.array([0.0011, 0.0011, 0.0011]), DT, 0.002) == DT  # |v| = 0.0019


def test_a_stall_waits_for_a_teacher_that_may_still_step_in():
    assert may_stall(None, 5.0, 2.0)
    off = SimpleNamespace(enabled=False, active=True, time_used=0.0, budget=1.0)
    assert may_stall(off, 0.0, 2.0)
    driving = SimpleNamespace(enabled=True, active=True, time_used=0.0, budget=1.0)
    assert not may_stall(driving, 5.0, 2.0)
    waiting = SimpleNamespace(enabled=True, active=False, time_used=0.5, budget=1.0)
    assert not may_stall(waiting, 1.9, 2.0)  # before the intent engages, budget left
    assert may_stall(waiting, 2.0, 2.0)  # engaged and not driving: the stall counts
    spent = SimpleNamespace(enabled=True, active=False, time_used=1.0, budget=1.0)
    assert may_stall(spent, 1.0, 2.0)


def test_env_applies_the_same_stall_rule():
    from envs.tasks.env import TaskEnv

    env = SimpleNamespace(
        teacher=SimpleNamespace(enabled=True, active=False, time_used=0.0, budget=1.0),
        intent=Intent(ReferencePath(np.eye(3)), engage_after=2.0),
    )
    assert not TaskEnv._may_stall(env, 1.0)
    assert TaskEnv._may_stall(env, 2.5)


# ------------------------------------------------------------------ start vs obstacle
@pytest.mark.parametrize(("gap", "refused"), [(0.049, True), (0.051, False)])
def test_start_near_the_obstacle_is_refused_within_the_flange_radius(gap, refused):
    task = make_task("reach-obstacle-v1")
    # a point beside the wall (along its thickness axis) at ``gap`` from its face
    thick_axis = task.obstacle_rot[:, 0]
    p = task.obstacle_pos.copy()
    p[2] = task.top - 0.05
    p = p - (task.obstacle_half[0] + gap) * thick_axis
    if refused:
        with pytest.raises(ConfigError, match=r"within 0\.05 m of"):
            task.check_points(p, "the start", starts=True)
    else:
        task.check_points(p, "the start", starts=True)
    task.check_points(p, "a point")  # only starts are checked against obstacles


def test_reach_config_refuses_a_start_box_at_the_wall():
    wall = make_task("reach-obstacle-v1")
    near = tuple(float(v) for v in wall.obstacle_pos[:2]) + (0.26,)
    with pytest.raises(ConfigError):
        make_task("reach-obstacle-v1", config={"train_start_center": near})
    assert dataclasses.replace(wall.config).train_start_center != near
