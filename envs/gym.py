"""The benchmark tasks as gymnasium environments.

Importing this module registers one id per task, ``lmds_bench/<task-name>``::

    import gymnasium
    import envs.gym  # noqa: F401  (registers the ids)

    env = gymnasium.make("lmds_bench/reach-obstacle-v1", arm="wam", teacher="perfect")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

The environment is the same MuJoCo simulation as :class:`envs.tasks.env.TaskEnv` (which
it wraps): the action is the end-effector velocity in the world frame, shape (3,) [m/s],
bounded by the task's speed cap (its config's ``max_speed``); the observation is a
``Dict`` of ``ee_position`` (3,) [m] (bounded by the arm's tracking workspace widened by
:data:`REACH_MARGIN`), ``ee_velocity`` (3,) [m/s] and ``joint_positions`` (7,) [rad]; the
reward is 1 on steps where the task has succeeded, else 0. An episode is
``terminated`` on success or on a failure the task detects (contact with an obstacle, a
stall) and ``truncated`` at the task's time limit.

``reset(seed=...)`` seeds the run's one ``np.random.Generator`` (the environment's
``np_random``), which draws the training starts and the noisy teacher's noise, and
starts the task's training schedule again (:meth:`envs.tasks.base.Task.restart`); the
same seed gives the same trajectory. ``reset(options={"start": [x, y, z]})`` starts from a
given point instead of a drawn training start.

With ``teacher=`` one of :data:`envs.teaching.teacher.PROFILES` other than ``"none"``, the
scripted teacher watches the episode and drives the arm where the motion strays from the
task's intent, as in the incremental loop; ``info`` says when it does and what it
commanded, so a learner can take its corrections as labels.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from envs.exceptions import ConfigError, InvalidCommandError, StateError
from envs.tasks.registry import all_names, make_task

__all__ = ["ENV_IDS", "LmdsBenchEnv", "env_id", "register_all"]

NAMESPACE = "lmds_bench"
"""The gymnasium namespace of the ids."""

REACH_MARGIN = 0.5
"""The ``ee_position`` bounds are the arm's tracking workspace widened by this [m]."""

MAX_EE_SPEED = 5.0
"""Bound of each ``ee_velocity`` component [m/s] (commands are capped far below it)."""


def env_id(task: str) -> str:
    """The gymnasium id of a task name, e.g. ``"lmds_bench/reach-obstacle-v1"``."""
    return f"{NAMESPACE}/{task}"


class LmdsBenchEnv(gymnasium.Env):
    """One benchmark task as a ``gymnasium.Env``.

    Args:
        task: a registered task name (see :data:`envs.ALL`).
        arm: one of ``envs.robot.arms.ARMS`` (the arm registry); None for the task's default arm.
        config: None (defaults), the task's config instance, or a dict of overrides.
        teacher: the scripted teacher's profile (:data:`envs.teaching.teacher.PROFILES`); ``"none"``
            (the default) leaves the action alone.
        seed: seed of the generator used until ``reset(seed=...)`` gives another.

    Raises:
        envs.exceptions.UnknownNameError: unknown task, arm or teacher profile.
        envs.exceptions.ConfigError: malformed overrides or invalid geometry.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 - gymnasium's API

    def __init__(
        self,
        task: str,
        arm: str | None = None,
        config: Any = None,
        teacher: str = "none",
        seed: int = 0,
    ) -> None:
        from envs.tasks.env import TaskEnv
        from envs.teaching.teacher import ScriptedTeacher

        built = make_task(task, arm, config, seed)
        self._env = TaskEnv(built, seed=seed)
        self._np_random = self._env.rng
        dt = self._env.controller.config.control_dt
        self._teacher = ScriptedTeacher(teacher, built.config, self._env.rng, dt)
        self.task = built
        self.teacher_profile = teacher
        cap = float(built.config.max_speed)
        self.speed_cap = cap
        self.action_space = spaces.Box(-cap, cap, shape=(3,), dtype=np.float64)
        lo, hi = built.workspace.lower - REACH_MARGIN, built.workspace.upper + REACH_MARGIN
        self.observation_space = spaces.Dict(
            {
                "ee_position": spaces.Box(lo, hi, dtype=np.float64),
                "ee_velocity": spaces.Box(-MAX_EE_SPEED, MAX_EE_SPEED, (3,), np.float64),
                "joint_positions": spaces.Box(-2 * np.pi, 2 * np.pi, (7,), np.float64),
            }
        )

    @property
    def dm_env(self) -> Any:
        """The wrapped :class:`envs.tasks.env.TaskEnv` (model, data, controller...)."""
        return self._env

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; see the module docstring for ``seed`` and ``options``.

        Raises:
            envs.exceptions.ConfigError: an unknown option, or ``options["start"]`` is
                unreachable or inside an obstacle (a ``ValueError``).
        """
        super().reset(seed=seed)
        if seed is not None:  # a new seed begins a new run: the task's schedule too
            self._env.task.restart()
        rng = self.np_random
        self._env.rng = rng
        self._teacher.rng = rng
        options = dict(options or {})
        start = options.pop("start", None)
        if options:
            raise ConfigError(f"unknown reset options {sorted(options)}; valid: ['start']")
        env = self._env
        env.teacher = self._teacher if self._teacher.enabled else None
        ts = env.reset(None if start is None else np.asarray(start, dtype=float))
        return self._obs(ts.observation), self._info()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Advance one control period (2 ms) with the end-effector velocity ``action``.

        Raises:
            envs.exceptions.InvalidCommandError: the action is not 3 finite numbers
                within the task's bounds.
            envs.exceptions.StateError: ``step`` before ``reset``, or after the episode
                ended (call ``reset``).
        """
        env = self._env
        if env.done:
            raise StateError("the episode has ended (or not started): call reset() first")
        a = np.asarray(action, dtype=float)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise InvalidCommandError(f"action must be 3 finite numbers [m/s], got {action!r}")
        if np.abs(a).max() > self.speed_cap + 1e-12:
            raise InvalidCommandError(
                f"action components must be within +-{self.speed_cap} m/s (the task's "
                f"max_speed), got {a.tolist()}"
            )
        ts = env.step(a)
        truncated = bool(ts.last() and env.failure == "time limit")
        terminated = bool(ts.last() and not truncated)
        return self._obs(ts.observation), float(ts.reward), terminated, truncated, self._info()

    def close(self) -> None:
        """Release nothing: the simulation needs no explicit close."""

    # ------------------------------------------------------------------ internals
    @staticmethod
    def _obs(observation: Any) -> dict[str, np.ndarray]:
        return {k: np.array(v, dtype=np.float64) for k, v in observation.items()}

    def _info(self) -> dict[str, Any]:
        env, teacher = self._env, self._teacher
        i = env.info
        clearance = float(i.clearance)
        return {
            "time": float(i.time),
            "success": bool(i.success),
            "contact": bool(i.contact),
            "failure": env.failure,
            "clearance": clearance if math.isfinite(clearance) else None,
            "teacher_active": bool(i.teacher_active),
            "commanded_velocity": np.array(i.commanded_velocity, dtype=float),
            "tracking_error": float(i.tracking_error),
            "saturated": bool(i.saturated),
            "teacher": {
                "profile": self.teacher_profile,
                "active": bool(teacher.active),
                "time_used": float(teacher.time_used),
                "interventions": int(teacher.interventions),
            },
        }


def register_all() -> tuple[str, ...]:
    """Register every task under :data:`NAMESPACE` (idempotent); returns the ids."""
    ids = []
    for name in all_names():
        gid = env_id(name)
        if gid not in gymnasium.registry:
            gymnasium.register(id=gid, entry_point=LmdsBenchEnv, kwargs={"task": name})
        ids.append(gid)
    return tuple(ids)


ENV_IDS = register_all()
"""The registered ids, one per task."""
