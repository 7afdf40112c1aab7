"""What a perturbation does to the simulated arm: pushes, lifts and target jumps.

Each test runs short episodes through the teaching loop's own episode
(``envs.teaching.loop._Run.episode``) with hand-made events, so the numbers below are
those of the real step, not of a copy of it.
"""

from __future__ import annotations

import numpy as np
import pytest

from envs.exceptions import ConfigError
from envs.perturb.apply import EpisodePerturbation, force_body
from envs.perturb.original import movable_learner
from envs.perturb.schedule import Event
from envs.tasks.env import TaskEnv
from envs.tasks.registry import make_task
from envs.teaching.hooks import NullHook
from envs.teaching.loop import _Run
from envs.teaching.teacher import ScriptedTeacher


class _Trace(NullHook):
    """Keeps each step's end-effector position and the force on the end effector's body."""

    def __init__(self, body: int) -> None:
        self.body = body
        self.x: list[np.ndarray] = []
        self.xfrc: list[np.ndarray] = []
        self.calls: list[tuple[int, float, np.ndarray]] = []

    def episode_start(self, episode, phase, data):
        self.x, self.xfrc, self.calls = [], [], []

    def step(self, record, data):
        self.x.append(record.ee_position.copy())
        self.xfrc.append(data.xfrc_applied[self.body].copy())

    def perturbation(self, episode, time, force):
        self.calls.append((episode, time, np.array(force)))


def _setup(task: str, arm: str, overrides: dict, learner: str = "none", movable: bool = False):
    t = make_task(task, arm, overrides, 0)
    env = TaskEnv(t, seed=0)
    if movable:
        policy, _, original = movable_learner(t, learner, None)
    else:
        policy, _ = t.make_learner(learner)
        original = None
    body = force_body(env, on_surface=False)[0]
    hook = _Trace(body)
    teacher = ScriptedTeacher("none", t.config, env.rng, env.controller.config.control_dt)
    return t, env, _Run(env, policy, teacher, hook), hook, original


def _run(run, hook, start, events, kind="force", **kwargs):
    def make(env):
        on_force = lambda t, f: hook.perturbation(0, t, f)  # noqa: E731
        return EpisodePerturbation(env, events, kind, 0.015, on_force=on_force, **kwargs)

    summary = run.episode(0, "perturbed", start, make)
    return summary, np.array(hook.x), np.array(hook.xfrc), list(hook.calls)


@pytest.mark.parametrize("mode", ["position", "torque"])
def test_a_push_reaches_the_arm_for_exactly_its_duration(mode):
    # the original DS alone runs into the wall after about 0.5 s: the push is before that
    task, env, run, hook, _ = _setup("reach-obstacle-v1", "wam", {"control_mode": mode})
    start = task.eval_starts()[0]
    clean, x0, f0, _ = _run(run, hook, start, [Event(50, 50, np.zeros(3))])
    intent = env.intent.path
    i, _ = intent.closest(x0[50])
    u = (x0[50] - intent.points[i]) / np.linalg.norm(x0[50] - intent.points[i])
    push = Event(50, 50, 100.0 * u)  # 100 N for 0.1 s, away from the intent
    pushed, x1, f1, calls = _run(run, hook, start, [push])
    assert np.all(f0 == 0.0)
    forced = np.flatnonzero(np.any(f1 != 0.0, axis=1))
    assert forced.tolist() == list(range(50, 100))  # set for its 50 steps, cleared after
    np.testing.assert_allclose(f1[50:100, :3], np.tile(100.0 * u, (50, 1)))
    assert [c[1] for c in calls[:1]] == [0.1] and np.all(calls[-1][2] == 0.0)
    assert len(calls) == 51  # every step it acts, and once cleared
    # the same motion before the push, off it along the push during it
    np.testing.assert_array_equal(x0[:50], x1[:50])
    gap = np.linalg.norm(x1[50:100] - x0[50:100], axis=1)
    assert gap.max() > 2e-3, gap.max()
    assert (x1[99] - x0[99]) @ u > 0.9 * gap.max()  # along the push
    dev_clean = max(intent.distance(x) for x in x0[50:100])
    dev_push = max(intent.distance(x) for x in x1[50:100])
    assert dev_push > dev_clean + 1e-3
    p = pushed["pushes"][0]
    assert p["applied"] and p["impulse_Ns"] == pytest.approx(10.0)
    assert p["magnitude_N"] == pytest.approx(100.0) and p["duration_s"] == pytest.approx(0.1)
    assert p["max_deviation_m"] >= dev_push  # from its onset until it recovers (never)
    assert pushed["cause"] == clean["cause"] == "after"  # the wall, well after the push
    assert np.all(env.data.xfrc_applied == 0.0)


def test_a_push_that_carries_the_arm_into_the_wall_is_the_push_s_fault():
    task, _env, run, hook, _ = _setup("reach-obstacle-v1", "wam", {})
    start = task.eval_starts()[0]
    toward = task.obstacle_pos - start
    toward[2] = 0.0
    toward *= 400.0 / np.linalg.norm(toward)  # 400 N towards the wall for 0.4 s
    s, *_ = _run(run, hook, start, [Event(25, 200, toward)])
    assert not s["success"] and s["failure"] == "contact"
    assert s["pushes"][0]["contact"] and s["cause"] == "push"
    assert s["time_to_recover_s"] is None


def test_a_target_jump_moves_the_attractor_and_the_success_target():
    # a low wall the straight line passes over: the original DS reaches its target
    cfg = {"obstacle_top": 0.06, "intent_clearance": 0.12}
    task, _env, run, hook, original = _setup("reach-obstacle-v1", "wam", cfg, movable=True)
    old = task.target.copy()
    offset = np.array([0.0, 0.03, 0.0])
    seen = []
    s = run.episode(
        0,
        "perturbed",
        task.eval_starts()[0],
        lambda env: EpisodePerturbation(
            env,
            [Event(100, 0, offset)],
            "jump",
            0.015,
            original=original,
            on_target=lambda t, x: seen.append((t, x, run.policy.attractor.copy())),
        ),
    )
    (t, new, attractor), x_end = seen[0], hook.x[-1]
    np.testing.assert_allclose(new, old + offset)
    np.testing.assert_allclose(attractor, old + offset)  # the policy's original followed
    assert t == pytest.approx(0.2) and s["success"]
    assert np.linalg.norm(x_end - new) < task.config.success_tolerance  # reached the new one
    assert np.linalg.norm(x_end - old) > 0.02
    assert s["jumps"][0]["target"] == pytest.approx((old + offset).tolist())
    assert s["time_to_recover_s"] is not None and s["cause"] is None
    np.testing.assert_array_equal(run.policy.attractor, old)  # reset after the episode
    assert original.offset is None


def test_only_a_task_with_a_target_point_can_have_it_moved():
    env = TaskEnv(make_task("polish-v1", "kuka"), seed=0)
    env.reset(env.task.eval_starts()[0])
    with pytest.raises(ConfigError, match="no target point"):
        env.move_target([0.5, 0.0, 0.2])
    with pytest.raises(ConfigError, match="builds its policy otherwise"):
        movable_learner(make_task("lasa-arm-v1", "kuka"), "gpmds", None)


def test_a_lift_breaks_the_tool_s_contact_and_the_force_comes_back():
    cfg = {"time_limit": 3.2, "stall_time": 50.0}
    task, env, run, _hook, _ = _setup("polish-v2", "kuka", cfg, learner="gpmds")
    body, _point = force_body(env, on_surface=True)
    assert env.model.body(body).name.endswith("tool")
    start = task.eval_starts()[0]
    lift = 30.0 * np.asarray(task.normal)

    def episode(force):
        def make(env):
            return EpisodePerturbation(
                env, [Event(1100, 100, force)], "force", 0.015, on_surface=True
            )

        return run.episode(0, "perturbed", start, make)

    lifted, still = episode(lift), episode(0.0 * lift)
    assert lifted["contact_broken"] and not still["contact_broken"]
    assert lifted["recontact_s"] is not None and 0.0 < lifted["recontact_s"] < 1.0
    assert lifted["force_error_after_recontact_n"] > 0.0  # the touch-down transient
    assert lifted["force_error_after_recontact_max_n"] >= lifted["force_error_after_recontact_n"]
    assert still["recontact_s"] is None and still["force_error_after_recontact_n"] is None
    assert lifted["pushes"][0]["contact_broken"]
