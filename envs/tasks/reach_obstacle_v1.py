"""``reach-obstacle-v1``: a discrete reach past an obstacle that blocks the straight path.

The original DS is linear to the target. A wall stands on the table where the straight
line from the centre of the training starts to the target crosses it (at
``obstacle_fraction`` of the way, across the line). The teacher's intent from a start is
the straight line lifted smoothly over the wall (``intent_clearance`` above its top).
Success: the end effector within ``success_tolerance`` of the target, no contact between
the arm and the wall, within the time limit. An episode ends on success, on contact, or at
the time limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.exceptions import ConfigError
from envs.robot.scene import BoxSpec, SceneConfig, TargetSpec
from envs.tasks.base import FLANGE_RADIUS, Intent, StartBoxConfig, Task, box_rotation
from envs.tasks.paths import ReferencePath, densify

__all__ = ["ReachObstacle", "ReachObstacleConfig", "default_config"]


@dataclass(frozen=True)
class ReachObstacleConfig(StartBoxConfig):
    """Geometry and settings of ``reach-obstacle-v1`` (world frame, [m], [s]).

    Attributes (beyond :class:`envs.tasks.base.StartBoxConfig`, whose start box and
    evaluation starts get this task's defaults):
        target: the reach target, (3,) [m].
        success_tolerance: end-effector distance to the target that counts as reached [m].
        obstacle_fraction: where along the straight line (training-start centre to
            target) the wall stands, in (0, 1).
        obstacle_pos: explicit box centre (3,) [m] (its top stays at ``obstacle_top``);
            null places the wall automatically: standing on the table, at
            ``obstacle_fraction`` of the straight line.
        obstacle_half_thickness: half thickness along the line [m].
        obstacle_half_width: half width across the line [m].
        obstacle_top: height of the wall's top [m] (it stands on the table, z = 0).
        intent_clearance: height of the intent above the wall's top [m].
    """

    time_limit: float = 8.0
    target: tuple[float, float, float] = (0.66, -0.10, 0.20)
    success_tolerance: float = 0.01
    obstacle_fraction: float = 0.5
    obstacle_pos: tuple[float, float, float] | None = None
    obstacle_half_thickness: float = 0.02
    obstacle_half_width: float = 0.08
    obstacle_top: float = 0.27
    intent_clearance: float = 0.05
    train_start_center: tuple[float, float, float] = (0.50, 0.10, 0.26)
    train_start_half_size: tuple[float, float, float] = (0.015, 0.015, 0.015)
    eval_starts: tuple[tuple[float, float, float], ...] = (
        (0.475, 0.10, 0.26),
        (0.525, 0.10, 0.26),
        (0.50, 0.125, 0.26),
        (0.50, 0.075, 0.26),
        (0.50, 0.10, 0.285),
        (0.50, 0.10, 0.235),
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 < self.obstacle_fraction < 1.0:
            raise ConfigError(f"obstacle_fraction must be in (0, 1), got {self.obstacle_fraction}")
        self._require_positive(
            "success_tolerance",
            "obstacle_half_thickness",
            "obstacle_half_width",
            "obstacle_top",
            "intent_clearance",
        )


_MAX_PATH_STEP = 0.002
"""Longest segment of the intent's polyline [m]."""


def default_config() -> ReachObstacleConfig:
    """The default ``reach-obstacle-v1`` config."""
    return ReachObstacleConfig()


def smoothstep(t: np.ndarray) -> np.ndarray:
    """3 t^2 - 2 t^3 on [0, 1], clipped outside."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


class ReachTracker:
    """Success of one reach episode: target within tolerance, no contact."""

    def __init__(self, target: np.ndarray, tolerance: float) -> None:
        self.target = target
        self.tolerance = tolerance
        self.success = False
        self.done = False
        self.failure = ""
        self.contact_steps = 0
        self.time_to_target: float | None = None
        self.final_distance = math.inf
        self.path_length = 0.0
        self._last: np.ndarray | None = None

    def update(self, t: float, x: np.ndarray, v: np.ndarray, contact: bool) -> None:
        if self._last is not None:
            d = x - self._last
            self.path_length += math.sqrt(float(d @ d))  # np.linalg.norm's own formula
        self._last = x
        e = x - self.target
        self.final_distance = math.sqrt(float(e @ e))
        if contact:
            self.contact_steps += 1
            self.done = True
            self.failure = "contact"
            return
        if self.final_distance < self.tolerance:
            self.success = True
            self.done = True
            self.time_to_target = t

    def metrics(self) -> dict[str, Any]:
        return {
            "final_distance_m": self.final_distance,
            "time_to_target_s": self.time_to_target,
            "contact": self.contact_steps > 0,
            "path_length_m": self.path_length,
        }


class ReachObstacle(Task):
    """``reach-obstacle-v1`` (default arm: WAM; runs on both)."""

    name = "reach-obstacle-v1"
    default_arm = "wam"
    config_class = ReachObstacleConfig
    config: ReachObstacleConfig

    def _build(self) -> None:
        c = self.config
        target = np.asarray(c.target, dtype=float)
        start = np.asarray(c.train_start_center, dtype=float)
        if c.obstacle_pos is None:
            p = start + c.obstacle_fraction * (target - start)
            pos = np.array([p[0], p[1], c.obstacle_top / 2])
        else:
            pos = np.asarray(c.obstacle_pos, dtype=float)
        self._place(
            target, start, pos, c.obstacle_top, c.obstacle_half_thickness, c.obstacle_half_width
        )

    def _place(
        self,
        target: np.ndarray,
        start_center: np.ndarray,
        pos: np.ndarray,
        top: float,
        half_thickness: float,
        half_width: float,
    ) -> None:
        """Set the target and the wall (centre ``pos``, top at ``top`` [m]), turned across
        the heading from ``start_center`` to ``target``."""
        d = target - start_center
        heading = math.atan2(d[1], d[0])
        self.target = target
        self.yaw = heading
        self.quat = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))
        self.obstacle_pos = pos
        half_height = top - pos[2]
        if half_height <= 0:
            raise ConfigError(f"obstacle_pos z ({pos[2]} m) must be below obstacle_top ({top} m)")
        self.obstacle_half = np.array([half_thickness, half_width, half_height])
        self.obstacle_rot = box_rotation(self.quat)
        self.top = float(pos[2] + self.obstacle_half[2])

    def _validate(self) -> None:
        super()._validate()
        self.check_points(self.target, "the target")
        self._check_target_clearance()
        self.check_points(
            np.array([*self.obstacle_pos[:2], self.top + self.config.intent_clearance]),
            "the intent's highest point (obstacle top + intent_clearance)",
        )

    def _check_target_clearance(self) -> None:
        """Refuse a target within FLANGE_RADIUS of the wall (the arm cannot reach it).

        The flange and the wrist come down onto the target pointing down; with the target
        closer to the wall than the flange's size they touch the wall (measured: with the
        wall at (0.58, -0.10) the target is 3.0 cm from it and both arms are blocked on
        the way down; at (0.68, 0), 4.6 cm, the KUKA arm is).
        """
        local = (self.target - self.obstacle_pos) @ self.obstacle_rot
        gap = float(np.linalg.norm(np.maximum(np.abs(local) - self.obstacle_half, 0.0)))
        if gap < FLANGE_RADIUS:
            raise ConfigError(
                f"the target {np.round(self.target, 4).tolist()} is {gap * 100:.1f} cm from "
                f"the wall; it must be at least {FLANGE_RADIUS * 100:.0f} cm clear of it "
                "(the flange and the wrist come down onto the target and would touch the "
                "wall): move the wall (obstacle_fraction, obstacle_pos) or the target"
            )

    def obstacle_boxes(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        return [(self.obstacle_pos, self.obstacle_half, self.obstacle_rot)]

    def scene_config(self) -> SceneConfig:
        return SceneConfig(
            arm=self.arm,
            obstacles=(
                BoxSpec(
                    "obstacle",
                    tuple(self.obstacle_pos),
                    tuple(self.obstacle_half),
                    quat=self.quat,
                ),
            ),
            targets=(
                TargetSpec("target", tuple(self.target), radius=self.config.success_tolerance),
            ),
        )

    def original_ds(self) -> Any:
        from lmds import LinearDS

        c = self.config
        return LinearDS(self.target, gain=c.ds_gain, max_speed=c.ds_max_speed)

    def intent(self, start: np.ndarray) -> Intent:
        """The straight line from ``start`` to the target, lifted smoothly over the wall."""
        c = self.config
        start = np.asarray(start, dtype=float)
        u = np.linspace(0.0, 1.0, 600)
        line = start[None, :] + u[:, None] * (self.target - start)[None, :]
        # Where the line passes the wall, as a fraction, and the half width of the lift.
        d = self.target - start
        horizontal = math.hypot(d[0], d[1])
        along = float((self.obstacle_pos[:2] - start[:2]) @ d[:2]) / max(horizontal**2, 1e-12)
        w = (self.obstacle_half[0] + FLANGE_RADIUS + 0.01) / max(horizontal, 1e-9)
        u1, u2 = max(along - w, 1e-3), min(along + w, 1 - 1e-3)
        bump = np.where(
            u < u1, smoothstep(u / u1), np.where(u > u2, smoothstep((1 - u) / (1 - u2)), 1.0)
        )
        z_clear = self.top + c.intent_clearance
        lift = np.maximum(z_clear - line[:, 2], 0.0)
        line[:, 2] += lift * bump
        # A wall near the start or the target clamps a ramp to a near-vertical segment;
        # densified so the pursuit's nearest point moves along it (the default geometry's
        # path, whose segments are all shorter than 2 mm, is unchanged).
        return Intent(ReferencePath(densify(line, _MAX_PATH_STEP), closed=False))

    def transit_waypoints(self, start: np.ndarray, current: np.ndarray) -> list[np.ndarray]:
        z = max(float(start[2]), float(current[2]), self.top + 0.08)
        return [np.array([current[0], current[1], z]), np.array([start[0], start[1], z])]

    def tracker(self, start: np.ndarray) -> ReachTracker:
        return ReachTracker(self.target, self.config.success_tolerance)

    def geometry(self) -> dict[str, Any]:
        return {
            "target": self.target.tolist(),
            "obstacles": [
                {
                    "name": "obstacle",
                    "pos": self.obstacle_pos.tolist(),
                    "size": self.obstacle_half.tolist(),
                    "quat": list(self.quat),
                }
            ],
        }
