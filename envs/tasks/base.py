"""The task interface and the ``dm_env`` environment every task runs in.

A :class:`Task` holds a task's geometry (from its frozen config), the original
dynamics, the start sets, the teacher's intent and the success criteria. A
:class:`TaskEnv` puts a task into MuJoCo: the action is the end-effector Cartesian
velocity (3,) [m/s], followed through :class:`envs.controller.CartesianVelocityController`
(mink IK); observations are the end-effector position and velocity and the joint
positions; :attr:`TaskEnv.info` says, after each step, whether the task has
succeeded, whether the arm touches an obstacle and whether the teacher drove the step.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple, Protocol

import dm_env
import mujoco
import numpy as np
from dm_env import specs

from envs.arms import ARMS
from envs.controller import WORKSPACES, CartesianVelocityController, ControllerConfig
from envs.exceptions import ConfigError, EnvsError, InvalidCommandError, UnknownNameError
from envs.scene import SceneConfig, build_scene, compile_scene
from envs.tasks.paths import ReferencePath

if TYPE_CHECKING:
    from envs.scene import SceneNames
    from envs.teacher import ScriptedTeacher

__all__ = [
    "Intent",
    "StepInfo",
    "Task",
    "TaskConfig",
    "TaskEnv",
    "Tracker",
]

FLANGE_RADIUS = 0.05
"""Radius [m] kept between a start point and an obstacle box (the flange link's size)."""

MAX_ACTION = 1.0
"""Largest action component [m/s] :meth:`TaskEnv.step` accepts."""


@dataclass(frozen=True)
class TaskConfig:
    """Settings every task has (each task's config adds its geometry).

    Attributes:
        time_limit: episode length limit [s].
        max_episodes: teacher-corrected training episodes at most.
        learning: ``"online"`` (each correction goes into GP-MDS when the teacher lets
            go, during the episode) or ``"episode"`` (all corrections after the episode).
        control_mode: controller mode, ``"position"`` or ``"torque"``.
        ds_gain: gain of the linear original DS [1/s].
        ds_max_speed: speed cap of the original DS [m/s].
        lengthscale: GP-MDS kernel lengthscale [m].
        signal_var: GP-MDS signal variance.
        noise_var: GP-MDS noise variance.
        angle_tol: GP-MDS selection threshold on the rotation [rad].
        speed_tol: GP-MDS selection threshold on kappa.
        min_attractor_distance: GP-MDS r0 [m]: no data, and M = I, close to the attractor.
        kappa_max: upper clip of the kappa training targets.
        max_speed: speed cap of the reshaped DS [m/s].
        teacher_tolerance: deviation from the intent [m] beyond which the teacher takes over.
        teacher_contact_margin: arm-obstacle clearance [m] below which it takes over.
        teacher_correction_time: longest single correction [s].
        teacher_budget: teacher time allowed per episode [s].
        teacher_speed: speed along the intent [m/s].
        teacher_lookahead: pure-pursuit lookahead along the intent [m].
        teacher_noise: velocity noise std of the ``noisy`` profile, per axis [m/s].
        teacher_late_factor: the ``late`` profile waits for this multiple of the tolerance
            (and of the contact margin's complement) before it intervenes.
        teacher_late_blend: the ``late`` profile commands this fraction of the intent's
            velocity plus the rest of the policy's (a partial correction).
        record_every: keep one correction pair every this many control steps (2 ms each).
        stall_speed: an episode ends as failed when the end effector moves slower than
            this [m/s] for ``stall_time`` without having succeeded.
        stall_time: see ``stall_speed`` [s].
    """

    time_limit: float = 10.0
    max_episodes: int = 8
    learning: str = "online"
    control_mode: str = "position"
    ds_gain: float = 1.5
    ds_max_speed: float = 0.15
    lengthscale: float = 0.04
    signal_var: float = 1.0
    noise_var: float = 0.01
    angle_tol: float = 0.15
    speed_tol: float = 0.2
    min_attractor_distance: float = 0.015
    kappa_max: float = 3.0
    max_speed: float = 0.2
    teacher_tolerance: float = 0.015
    teacher_contact_margin: float = 0.02
    teacher_correction_time: float = 4.0
    teacher_budget: float = 12.0
    teacher_speed: float = 0.12
    teacher_lookahead: float = 0.02
    teacher_noise: float = 0.01
    teacher_late_factor: float = 2.0
    teacher_late_blend: float = 0.6
    record_every: int = 10
    stall_speed: float = 0.002
    stall_time: float = 1.0

    def __post_init__(self) -> None:
        positive = (
            "time_limit",
            "ds_gain",
            "ds_max_speed",
            "lengthscale",
            "signal_var",
            "noise_var",
            "kappa_max",
            "max_speed",
            "teacher_tolerance",
            "teacher_correction_time",
            "teacher_speed",
            "teacher_lookahead",
            "teacher_late_factor",
            "stall_time",
        )
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a positive finite number, got {v!r}")
        for name in (
            "angle_tol",
            "speed_tol",
            "min_attractor_distance",
            "teacher_contact_margin",
            "teacher_budget",
            "teacher_noise",
            "stall_speed",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be a non-negative finite number, got {v!r}")
        if not 0.0 < self.teacher_late_blend <= 1.0:
            raise ConfigError(
                f"teacher_late_blend must be in (0, 1], got {self.teacher_late_blend}"
            )
        if self.max_episodes < 1:
            raise ConfigError(f"max_episodes must be >= 1, got {self.max_episodes}")
        if self.record_every < 1:
            raise ConfigError(f"record_every must be >= 1, got {self.record_every}")
        if self.learning not in ("online", "episode"):
            raise ConfigError(f"learning must be 'online' or 'episode', got {self.learning!r}")
        if self.control_mode not in ("position", "torque"):
            raise ConfigError(
                f"control_mode must be 'position' or 'torque', got {self.control_mode!r}"
            )


class Intent(NamedTuple):
    """What the teacher wants in an episode.

    Attributes:
        path: the reference path or pattern (:class:`ReferencePath`).
        engage_after: the teacher judges the deviation from the path only from this
            episode time on [s] (before it, the approach is free; contact still counts).
    """

    path: ReferencePath
    engage_after: float = 0.0

    def engaged(self, t: float) -> bool:
        """Whether the deviation from the path counts at episode time ``t`` [s]."""
        return t >= self.engage_after


class Tracker(Protocol):
    """Success bookkeeping of one episode (one per episode, from :meth:`Task.tracker`)."""

    success: bool
    done: bool

    def update(self, t: float, x: np.ndarray, v: np.ndarray, contact: bool) -> None:
        """After each step: time [s], end effector position (3,) [m], velocity (3,) [m/s]."""

    def metrics(self) -> dict[str, Any]:
        """JSON-able metrics of the episode so far."""


class StepInfo(NamedTuple):
    """What the last environment step did.

    Attributes:
        time: episode time after the step [s].
        success: the task's success flag so far in the episode.
        contact: the arm touched an obstacle in this step.
        teacher_active: the teacher drove this step.
        clearance: smallest arm-obstacle distance [m] (capped at 0.05; inf without obstacles).
        commanded_velocity: velocity sent to the controller, (3,) [m/s].
        policy_velocity: the action given to :meth:`TaskEnv.step`, (3,) [m/s].
        achieved_velocity: end-effector velocity over the step, (3,) [m/s].
        tracking_error: |achieved - commanded| / max(|commanded|, 1e-6).
        saturated: the controller could not follow the command this step.
    """

    time: float
    success: bool
    contact: bool
    teacher_active: bool
    clearance: float
    commanded_velocity: np.ndarray
    policy_velocity: np.ndarray
    achieved_velocity: np.ndarray
    tracking_error: float
    saturated: bool


class Task(ABC):
    """A benchmark task: geometry, original DS, starts, intent and success criteria.

    Args:
        arm: arm name, one of :attr:`arms`.
        config: the task's frozen config.

    Raises:
        UnknownNameError: the arm is not one of :attr:`arms`.
        ConfigError: the geometry is invalid: a point outside the arm's tracking
            workspace (unreachable), or a start inside an obstacle.
    """

    name: ClassVar[str]
    default_arm: ClassVar[str]
    arms: ClassVar[tuple[str, ...]] = ARMS
    config_class: ClassVar[type[TaskConfig]]

    def __init__(self, arm: str, config: TaskConfig) -> None:
        if arm not in self.arms:
            raise UnknownNameError(
                f"unknown arm {arm!r} for task {self.name}; available: {', '.join(self.arms)}"
            )
        if not isinstance(config, self.config_class):
            raise ConfigError(
                f"task {self.name} needs a {self.config_class.__name__}, "
                f"got {type(config).__name__}"
            )
        self.arm = arm
        self.config = config
        self.workspace = WORKSPACES[arm]
        self._build()
        self._validate()

    # ---------------------------------------------------------------- to implement
    def _build(self) -> None:  # noqa: B027 - optional hook
        """Derive the geometry from the config (called before validation)."""

    @abstractmethod
    def scene_config(self) -> SceneConfig:
        """The MuJoCo scene of the task."""

    @abstractmethod
    def original_ds(self) -> Any:
        """The original dynamics f (an ``lmds.DynamicalSystem`` in 3-D, metres)."""

    @abstractmethod
    def intent(self, start: np.ndarray) -> Intent:
        """The teacher's intent for an episode from ``start`` (shape (3,), [m])."""

    @abstractmethod
    def tracker(self, start: np.ndarray) -> Tracker:
        """A fresh success tracker for an episode from ``start``."""

    @abstractmethod
    def geometry(self) -> dict[str, Any]:
        """The task geometry as JSON-able values (targets, obstacles, pattern...)."""

    # ---------------------------------------------------------------- defaults
    def make_policy(self) -> Any:
        """The policy before any correction: GP-MDS on :meth:`original_ds`, no data."""
        from lmds import GPMDS

        c = self.config
        return GPMDS(
            self.original_ds(),
            lengthscale=c.lengthscale,
            signal_var=c.signal_var,
            noise_var=c.noise_var,
            angle_tol=c.angle_tol,
            speed_tol=c.speed_tol,
            min_attractor_distance=c.min_attractor_distance,
            kappa_max=c.kappa_max,
            max_speed=c.max_speed,
        )

    def obstacle_boxes(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Obstacles as (centre (3,), half size (3,), rotation (3, 3)) in [m]."""
        return []

    def avoid_geoms(self, names: SceneNames) -> tuple[str, ...]:
        """Geoms the IK keeps away from (the table; obstacles are for the policy to avoid)."""
        return tuple(names.table_geoms)

    def contact_geoms(self, names: SceneNames) -> tuple[str, ...]:
        """Geoms whose contact with the arm counts as a collision."""
        return tuple(names.obstacle_geoms)

    def training_start(self, rng: np.random.Generator) -> np.ndarray:
        """A training start drawn uniformly from the config's start box, (3,) [m].

        Uses the config's ``train_start_center`` and ``train_start_half_size``.
        """
        c = np.asarray(self.config.train_start_center)
        h = np.asarray(self.config.train_start_half_size)
        return c + rng.uniform(-1.0, 1.0, 3) * h

    def eval_starts(self) -> np.ndarray:
        """The deterministic held-out evaluation starts (config ``eval_starts``), (M, 3) [m]."""
        return np.array(self.config.eval_starts, dtype=float)

    def transit_waypoints(self, start: np.ndarray, current: np.ndarray) -> list[np.ndarray]:
        """Points the arm is driven through (unrecorded) from ``home`` to the start."""
        return [start]

    def region(self) -> tuple[np.ndarray, np.ndarray]:
        """The box (lo (3,), hi (3,)) [m] in which the task happens (the arm's workspace)."""
        return self.workspace.lower.copy(), self.workspace.upper.copy()

    def check_points(self, points: np.ndarray, what: str, *, starts: bool = False) -> None:
        """Raise ConfigError if a point is outside the workspace or (starts) in an obstacle.

        Args:
            points: shape (N, 3), [m].
            what: what the points are, for the message.
            starts: also refuse points within :data:`FLANGE_RADIUS` of an obstacle box.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        inside = self.workspace.contains(pts)
        if not np.all(inside):
            bad = pts[~inside][0]
            lo, hi = self.workspace.lower, self.workspace.upper
            raise ConfigError(
                f"{what} {np.round(bad, 4).tolist()} is unreachable for the {self.arm} arm: "
                f"outside its tracking workspace x {lo[0]:.2f}..{hi[0]:.2f}, "
                f"y {lo[1]:.2f}..{hi[1]:.2f}, z {lo[2]:.2f}..{hi[2]:.2f} m"
            )
        if starts:
            for center, half, rot in self.obstacle_boxes():
                local = (pts - center) @ rot
                excess = np.maximum(np.abs(local) - half, 0.0)
                dist = np.linalg.norm(excess, axis=1)
                if np.any(dist < FLANGE_RADIUS):
                    bad = pts[int(np.argmin(dist))]
                    raise ConfigError(
                        f"{what} {np.round(bad, 4).tolist()} is inside (or within "
                        f"{FLANGE_RADIUS} m of) an obstacle"
                    )

    def _validate(self) -> None:
        c = self.config
        center = np.asarray(c.train_start_center)
        half = np.asarray(c.train_start_half_size)
        corners = center + half * np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        )
        self.check_points(corners, "a training start", starts=True)
        self.check_points(self.eval_starts(), "an evaluation start", starts=True)


def box_rotation(quat: tuple[float, ...]) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z)."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    return mat.reshape(3, 3)


class TaskEnv(dm_env.Environment):
    """A task in MuJoCo as a ``dm_env.Environment``.

    Args:
        task: the task.
        seed: seed of the environment's ``np.random.Generator`` (training starts, the
            noisy teacher); the same seed gives the same trajectory.

    The action is the end-effector velocity in the world frame, shape (3,), [m/s]
    (orientation held). Observations: ``ee_position`` (3,) [m], ``ee_velocity`` (3,)
    [m/s], ``joint_positions`` (7,) [rad]. The reward is 1 on steps where the task has
    succeeded, else 0. An episode ends on success, on a failure the task detects
    (contact, stall) or at the time limit.
    """

    def __init__(self, task: Task, seed: int = 0) -> None:
        self.task = task
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.scene = build_scene(task.scene_config())
        self.model = compile_scene(self.scene.root)
        self.data = mujoco.MjData(self.model)
        names = self.scene.names
        self.names = names
        self._key = self.model.key(names.keyframe).id
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._key)
        self.controller = CartesianVelocityController.from_scene(
            self.model,
            self.data,
            names,
            config=ControllerConfig(mode=task.config.control_mode),
            avoid=task.avoid_geoms(names),
        )
        self.controller.reset()
        m = self.model
        self._arm_ids = np.array([m.geom(g).id for g in names.arm_collision_geoms])
        self._obs_ids = np.array([m.geom(g).id for g in task.contact_geoms(names)], dtype=int)
        self._is_arm = np.zeros(m.ngeom, dtype=bool)
        self._is_arm[self._arm_ids] = True
        self._is_obs = np.zeros(m.ngeom, dtype=bool)
        self._is_obs[self._obs_ids] = True
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in names.joints])
        self._dt = self.controller.config.control_dt
        self.teacher: ScriptedTeacher | None = None
        self._tracker: Tracker | None = None
        self._intent: Intent | None = None
        self._start: np.ndarray | None = None
        self._v = np.zeros(3)
        self._x = self.controller.ee_position
        self._slow_time = 0.0
        self._done = True
        self._info: StepInfo | None = None
        self.failure = ""

    # ------------------------------------------------------------------ dm_env API
    def observation_spec(self) -> OrderedDict[str, specs.Array]:
        return OrderedDict(
            ee_position=specs.Array((3,), np.float64, "ee_position"),
            ee_velocity=specs.Array((3,), np.float64, "ee_velocity"),
            joint_positions=specs.Array((7,), np.float64, "joint_positions"),
        )

    def action_spec(self) -> specs.BoundedArray:
        return specs.BoundedArray((3,), np.float64, -MAX_ACTION, MAX_ACTION, "ee_velocity_command")

    def reset(self, start: np.ndarray | None = None) -> dm_env.TimeStep:
        """Start an episode.

        Args:
            start: the end-effector start (3,) [m]; None draws a training start from the
                environment's generator. The arm is driven there from ``home`` first
                (not part of the episode), then the episode clock starts at 0.

        Returns:
            The first TimeStep.
        """
        task = self.task
        if start is None:
            start = task.training_start(self.rng)
        start = np.asarray(start, dtype=float)
        task.check_points(start, "the start", starts=True)
        m, d, ctrl = self.model, self.data, self.controller
        mujoco.mj_resetDataKeyframe(m, d, self._key)
        ctrl.reset()
        for wp in task.transit_waypoints(start, ctrl.ee_position):
            self._drive_to(np.asarray(wp, dtype=float), final=False)
        self._drive_to(start, final=True)
        d.qvel[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        ctrl.reset()
        self._start = start.copy()
        self._x = ctrl.ee_position
        self._intent = task.intent(start)
        self._tracker = task.tracker(start)
        if self.teacher is not None:
            self.teacher.begin_episode(self._intent)
        self._v = np.zeros(3)
        self._slow_time = 0.0
        self._done = False
        self.failure = ""
        self._info = StepInfo(
            0.0, False, False, False, self._clearance(), np.zeros(3), np.zeros(3),
            np.zeros(3), 0.0, False,
        )  # fmt: skip
        return dm_env.restart(self._observation())

    def step(self, action: np.ndarray) -> dm_env.TimeStep:
        """Advance one control period (2 ms) with the end-effector velocity ``action``."""
        if self._done:
            return self.reset()
        try:
            v = np.asarray(action, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidCommandError(f"action must be 3 numbers, got {action!r}") from exc
        if v.shape != (3,) or not np.isfinite(v).all():
            raise InvalidCommandError(f"action must be finite of shape (3,), got {v!r}")
        if np.abs(v).max() > MAX_ACTION:
            raise InvalidCommandError(
                f"action components must be within +-{MAX_ACTION} m/s, got {v.tolist()}"
            )
        ctrl, task = self.controller, self.task
        x = self._x
        t = float(self.data.time)
        clearance = self._clearance()
        active = False
        cmd = v
        if self.teacher is not None:
            cmd, active = self.teacher.act(t, x, v, clearance)
        status = ctrl.step(cmd)
        contact = self._contact()
        x_new = ctrl.ee_position
        self._x = x_new
        t_new = float(self.data.time)
        self._v = status.achieved_velocity
        tracker = self._tracker
        assert tracker is not None
        tracker.update(t_new, x_new, self._v, contact)
        speed = math.sqrt(float(self._v @ self._v))
        self._slow_time = self._slow_time + self._dt if speed < task.config.stall_speed else 0.0
        if tracker.done:
            self._done = True
            self.failure = "" if tracker.success else getattr(tracker, "failure", "failed")
        elif self._slow_time >= task.config.stall_time and self._may_stall(t_new):
            self._done = True
            self.failure = "stalled"
        elif t_new >= task.config.time_limit - 1e-9:
            self._done = True
            self.failure = "" if tracker.success else "time limit"
        nc = math.sqrt(float(cmd @ cmd))
        self._info = StepInfo(
            t_new,
            tracker.success,
            contact,
            active,
            clearance,
            np.array(cmd, dtype=float),
            v,
            self._v,
            status.velocity_error / max(nc, 1e-6),
            status.saturated,
        )
        obs = self._observation()
        reward = 1.0 if tracker.success else 0.0
        if self._done:
            return dm_env.termination(reward, obs)
        return dm_env.transition(reward, obs)

    # ------------------------------------------------------------------ accessors
    @property
    def info(self) -> StepInfo:
        """What the last step did (success, contact, teacher intervention...)."""
        if self._info is None:
            raise EnvsError("call reset() first")
        return self._info

    @property
    def tracker(self) -> Tracker:
        """The success tracker of the current episode."""
        if self._tracker is None:
            raise EnvsError("call reset() first")
        return self._tracker

    @property
    def intent(self) -> Intent:
        """The teacher's intent for the current episode."""
        if self._intent is None:
            raise EnvsError("call reset() first")
        return self._intent

    @property
    def ee_position(self) -> np.ndarray:
        """End-effector position, shape (3,), [m]."""
        return self.controller.ee_position

    @property
    def done(self) -> bool:
        """Whether the current episode has ended."""
        return self._done

    # ------------------------------------------------------------------ internals
    def _may_stall(self, t: float) -> bool:
        """A stall ends the episode unless a teacher could still step in."""
        teacher = self.teacher
        if teacher is None or not teacher.enabled:
            return True
        return not teacher.active and not (
            teacher.time_used < teacher.budget and t < self.intent.engage_after
        )

    def _observation(self) -> OrderedDict[str, np.ndarray]:
        return OrderedDict(
            ee_position=self._x,
            ee_velocity=np.array(self._v),
            joint_positions=self.data.qpos[self._qadr].copy(),
        )

    def _clearance(self) -> float:
        if self._obs_ids.size == 0:
            return math.inf
        m, d = self.model, self.data
        best = 0.05
        for a in self._arm_ids:
            for o in self._obs_ids:
                dist = mujoco.mj_geomDistance(m, d, int(a), int(o), 0.05, None)
                best = min(best, dist)
        return best

    def _contact(self) -> bool:
        n = self.data.ncon
        if n == 0 or self._obs_ids.size == 0:
            return False
        g = self.data.contact.geom[:n]
        a, b = g[:, 0], g[:, 1]
        hit = (self._is_arm[a] & self._is_obs[b]) | (self._is_obs[a] & self._is_arm[b])
        return bool(hit.any())

    def _drive_to(self, target: np.ndarray, *, final: bool) -> None:
        """Move the end effector to ``target`` with a proportional law (unrecorded)."""
        ctrl = self.controller
        tol = 5e-4 if final else 5e-3
        for _ in range(int(6.0 / self._dt)):
            e = target - ctrl.ee_position
            dist = math.sqrt(float(e @ e))
            if dist < tol:
                if not final:
                    return
                if math.sqrt(float(self._v @ self._v)) < 2e-3:
                    return
            v = 10.0 * e
            n = math.sqrt(float(v @ v))
            if n > 0.25:
                v *= 0.25 / n
            self._v = ctrl.step(v).achieved_velocity
        e = target - ctrl.ee_position
        raise EnvsError(
            f"could not bring the end effector to {np.round(target, 4).tolist()} "
            f"(still {math.sqrt(float(e @ e)) * 1e3:.1f} mm away)"
        )
