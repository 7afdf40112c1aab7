"""Core paths of the suite that the other tests do not run (issue 16, item 6).

Short episodes through config overrides; everything through the public entry points.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np
import pytest

import envs
from envs.tasks.lasa_arm_v1 import PlanarPolicy
from envs.teaching.loop import run_task

ONE_START = {"eval_starts": [[0.50, 0.10, 0.26]]}


@pytest.fixture(scope="module")
def lasa_env():
    return envs.load("lasa-arm-v1")


@pytest.fixture(scope="module")
def lasa_policy(lasa_env):
    return lasa_env.task.make_policy()


def _plane_points(task, n, rng, far=0.0):
    """World points on the drawing plane around the attractor, (n, 3) [m]."""
    uv = rng.uniform(-0.08, 0.08, size=(n, 2)) + far
    return task.attractor + uv @ task.basis.T


# ---------------------------------------------------------------- PlanarPolicy
def test_planar_policy_velocity_batch_equals_velocity(lasa_env, lasa_policy):
    assert isinstance(lasa_policy, PlanarPolicy)
    rng = np.random.default_rng(0)
    X = _plane_points(lasa_env.task, 60, rng)
    X += 0.02 * rng.normal(size=X.shape) * lasa_policy.normal  # off the plane too
    V = lasa_policy.velocity_batch(X)
    assert V.shape == (60, 3)
    for i in range(0, 60, 7):
        np.testing.assert_allclose(V[i], lasa_policy.velocity(X[i]), rtol=1e-10, atol=1e-13)
    cap = lasa_policy.max_speed
    assert np.linalg.norm(V, axis=1).max() <= cap * (1 + 1e-12)
    # off-plane offsets decay: the normal component points back to the plane
    off = (X - lasa_env.task.attractor) @ lasa_policy.normal
    vn = V @ lasa_policy.normal
    moving = np.abs(off) > 1e-3
    assert (np.sign(vn[moving]) == -np.sign(off[moving])).all()
    np.testing.assert_array_equal(lasa_policy.velocity_batch(lasa_policy.attractor[None]), 0.0)


def test_planar_policy_add_demonstration_learns_a_world_correction(lasa_env):
    task = lasa_env.task
    policy = task.make_policy()
    n0 = policy.n_points
    rng = np.random.default_rng(1)
    # a straight correction far from the LASA data, moving along the plane's v axis
    t = np.linspace(0.0, 1.0, 40)[:, None]
    start = task.attractor + task.basis @ np.array([0.12, 0.2])
    X = start + t * 0.06 * task.basis[:, 1]
    Xdot = np.tile(0.1 * task.basis[:, 1], (40, 1))
    X_off = X + 0.01 * rng.normal(size=(40, 1)) * policy.normal  # projected into the plane
    before = policy.velocity_batch(X)
    kept = policy.add_demonstration(X_off, Xdot)
    assert kept >= 1 and policy.n_points == n0 + kept
    assert (policy.X[n0:] @ policy.normal - task.attractor @ policy.normal) == pytest.approx(
        0.0, abs=1e-12
    )  # stored in the plane
    after = policy.velocity_batch(X[15:-5])
    unit = task.basis[:, 1]

    def cos_to_target(V):
        return (V @ unit) / np.linalg.norm(V, axis=1)

    assert cos_to_target(after).min() > 0.95  # now follows the correction
    assert cos_to_target(before[15:-5]).mean() < cos_to_target(after).mean()


# ---------------------------------------------------------------- lasa-arm failure
def test_lasa_arm_straight_path_fails_as_too_far_from_the_demonstrations(lasa_env):
    env = lasa_env
    task = env.task
    ts = env.reset(task.eval_starts()[0])
    steps = 0
    while not ts.last():
        x = ts.observation["ee_position"]
        v = 2.0 * (task.attractor - x)  # a straight line: not the S shape
        n = np.linalg.norm(v)
        ts = env.step(v * min(1.0, 0.2 / max(n, 1e-12)))
        steps += 1
    assert env.tracker.done and not env.tracker.success
    assert env.failure == "path too far from the demonstrations"
    m = env.tracker.metrics()
    assert m["final_distance_m"] < task.config.success_tolerance
    assert m["mean_reference_distance_m"] > task.config.path_tolerance
    assert ts.reward == 0.0 and steps * 0.002 < task.config.time_limit


# ---------------------------------------------------------------- TaskEnv
def test_stall_ends_the_episode_and_step_after_the_end_resets():
    env = envs.load("reach-obstacle-v1", config={"stall_time": 0.1, **ONE_START})
    ts = env.reset()
    steps = 0
    while not ts.last():
        ts = env.step(np.zeros(3))
        steps += 1
    assert env.failure == "stalled" and env.done
    assert steps * 0.002 == pytest.approx(0.1, abs=0.01)  # long before the time limit
    assert not env.tracker.success
    # a step after the end starts a new episode: a FIRST time step at t = 0
    ts = env.step(np.zeros(3))
    assert ts.first() and not env.done and env.failure == ""
    assert env.data.time == 0.0
    ts = env.step(np.array([0.05, 0.0, 0.0]))
    assert ts.mid()


# ---------------------------------------------------------------- run_task variants
class RecordingHook:
    def __init__(self, fail_at: str | None = None):
        self.events: list[tuple] = []
        self.fail_at = fail_at
        self.aborted = 0

    def _note(self, name, *args):
        self.events.append((name, *args))
        if name == self.fail_at:
            raise RuntimeError(f"hook failed in {name}")

    def run_start(self, task, arm, model, data, info):
        self._note("run_start")

    def episode_start(self, episode, phase, data):
        self._note("episode_start", episode, phase)

    def step(self, record, data):
        self._note("step", record.episode)

    def learning_update(self, episode, model, region):
        self._note("learning_update", episode, model.n_points)

    def episode_end(self, episode, phase, summary):
        self._note("episode_end", episode, phase)

    def run_end(self, result):
        self._note("run_end")

    def abort(self):
        self.aborted += 1


def test_run_task_calls_the_hook_abort_when_a_hook_raises():
    hook = RecordingHook(fail_at="episode_start")
    with pytest.raises(RuntimeError, match="hook failed in episode_start"):
        run_task("reach-obstacle-v1", seed=0, config=ONE_START, episodes=1, hook=hook).to_dict()
    assert hook.aborted == 1
    assert [e[0] for e in hook.events] == ["run_start", "episode_start"]


def test_run_task_without_abort_lets_the_exception_through():
    class NoAbort(RecordingHook):
        abort = None  # no abort method: the error still propagates

    hook = NoAbort(fail_at="episode_start")
    with pytest.raises(RuntimeError, match="hook failed"):
        run_task("reach-obstacle-v1", seed=0, config=ONE_START, episodes=1, hook=hook).to_dict()


def test_episode_learning_adds_the_corrections_after_the_episode():
    hook = RecordingHook()
    cfg = {"learning": "episode", "time_limit": 4.0, **ONE_START}
    res = run_task("reach-obstacle-v1", seed=0, config=cfg, episodes=1, hook=hook).to_dict()
    ep = res["episodes"][0]
    assert ep["interventions"] >= 1 and ep["points_added"] >= 1
    names = [e[0] for e in hook.events]
    first_update = names.index("learning_update")
    last_step_ep0 = max(i for i, e in enumerate(hook.events) if e[0] == "step" and e[1] == 0)
    assert first_update > last_step_ep0  # nothing learned during the episode
    assert names.index("episode_end") > first_update
    assert res["points_kept"] == ep["points_total"] >= ep["points_added"]


def test_a_task_runs_in_torque_mode():
    cfg = {"control_mode": "torque", "time_limit": 4.0, **ONE_START}
    res = run_task("reach-obstacle-v1", seed=0, config=cfg, episodes=1).to_dict()
    assert res["config"]["control_mode"] == "torque"
    ep = res["episodes"][0]
    assert ep["steps"] > 100 and ep["duration_s"] == pytest.approx(ep["steps"] * 0.002)
    assert np.isfinite(ep["tracking_error_mean"]) and ep["tracking_error_mean"] < 0.5
    assert len(res["evaluation"]) == 1
    assert res["evaluation"][0]["failure"] in ("", "time limit", "stalled", "contact")
