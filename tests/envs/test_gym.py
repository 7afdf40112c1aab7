"""The gymnasium interface: registration, spaces, seeding, episodes, env_checker."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
import envs.gym
from envs.exceptions import EnvsError, InvalidCommandError, UnknownNameError

SHORT = {"time_limit": 0.6}  # short episodes keep the tests fast


def test_every_task_is_registered():
    assert set(envs.gym.ENV_IDS) == {f"lmds_bench/{n}" for n in envs.ALL}
    for gid in envs.gym.ENV_IDS:
        assert gid in gymnasium.registry


@pytest.mark.parametrize("task", sorted(envs.ALL))
def test_check_env_passes(task):
    env = gymnasium.make(f"lmds_bench/{task}", config=SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_spaces_follow_the_task():
    env = gymnasium.make("lmds_bench/reach-obstacle-v1", arm="wam")
    cap = env.unwrapped.task.config.max_speed
    assert env.action_space.shape == (3,)
    np.testing.assert_array_equal(env.action_space.high, [cap] * 3)
    np.testing.assert_array_equal(env.action_space.low, [-cap] * 3)
    obs, info = env.reset(seed=3)
    assert set(obs) == {"ee_position", "ee_velocity", "joint_positions"}
    assert obs["joint_positions"].shape == (7,)
    assert env.observation_space.contains(obs)
    assert info["success"] is False and info["teacher_active"] is False
    assert env.unwrapped.task.arm == "wam"


def test_same_seed_same_trajectory_other_seed_other_start():
    def rollout(seed):
        env = gymnasium.make("lmds_bench/reach-obstacle-v1", config=SHORT)
        obs, _ = env.reset(seed=seed)
        path = [obs["ee_position"]]
        for _ in range(50):
            obs, *_ = env.step(np.array([0.05, -0.02, 0.01]))
            path.append(obs["ee_position"])
        return np.array(path)

    a, b, c = rollout(7), rollout(7), rollout(8)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a[0] - c[0]).max() > 1e-4


def test_zero_action_without_teacher_ends_by_the_time_limit():
    env = gymnasium.make("lmds_bench/polish-v1", config={"time_limit": 1.5})
    env.reset(seed=0)
    terminated = truncated = False
    for _ in range(int(1.5 / 0.002) + 1):  # one step per 2 ms control period
        _, reward, terminated, truncated, info = env.step(np.zeros(3))
        if terminated or truncated:
            break
    assert terminated or truncated
    assert info["time"] <= 1.5 + 1e-9
    assert not info["success"] and reward == 0.0
    assert info["failure"] in ("stalled", "time limit")
    assert truncated == (info["failure"] == "time limit")
    with pytest.raises(EnvsError, match="reset"):
        env.step(np.zeros(3))


def test_time_limit_truncates():
    env = gymnasium.make(
        "lmds_bench/reach-obstacle-v1", config={"time_limit": 0.2, "stall_time": 5.0}
    )
    env.reset(seed=0)
    truncated = terminated = False
    while not (truncated or terminated):
        _, _, terminated, truncated, info = env.step(np.zeros(3))
    assert truncated and not terminated and info["failure"] == "time limit"


def test_teacher_drives_and_info_says_so():
    env = gymnasium.make(
        "lmds_bench/reach-obstacle-v1", teacher="perfect", config={"time_limit": 2.0}
    )
    env.reset(seed=0)
    active = []
    for _ in range(1000):
        # push away from the intent so the teacher has to step in
        _, _, terminated, truncated, info = env.step(np.array([0.0, 0.0, 0.15]))
        active.append(info["teacher_active"])
        if info["teacher_active"]:
            # what it commanded is not what the policy asked for
            assert not np.allclose(info["commanded_velocity"], [0.0, 0.0, 0.15])
        if terminated or truncated:
            break
    assert any(active)
    assert info["teacher"]["interventions"] >= 1 and info["teacher"]["time_used"] > 0


def test_reset_start_option_and_bad_input():
    env = gymnasium.make("lmds_bench/reach-obstacle-v1", config=SHORT)
    start = env.unwrapped.task.eval_starts()[0]
    obs, _ = env.reset(seed=0, options={"start": start})
    np.testing.assert_allclose(obs["ee_position"], start, atol=1e-3)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"begin": start})
    env.reset(seed=0)
    with pytest.raises(InvalidCommandError, match="max_speed"):
        env.step(np.array([0.5, 0.0, 0.0]))
    with pytest.raises(InvalidCommandError):
        env.step(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(UnknownNameError, match="available"):
        gymnasium.make("lmds_bench/reach-obstacle-v1", teacher="oracle")
