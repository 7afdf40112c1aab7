"""``polish-v1``: a periodic polishing pattern around a spot on a surface.

The original DS is linear to the spot (``tool_offset`` above the surface). The teacher's
intent is an ellipse around the spot in the plane ``tool_offset`` above the surface,
travelled at ``teacher.speed``; it judges the motion only from ``engage_time`` on (the
approach from above is free). A demonstrated cycle
that encircles the attractor becomes a limit cycle of the reshaped DS (docs/method.md#guarantees).

Success: after ``transient_time``, ``n_cycles`` consecutive cycles (phase about the spot
advancing by 2 pi in the pattern's direction) each staying within ``cycle_tolerance`` of
the ellipse and within ``height_tolerance`` of the plane, with periods whose spread
(max - min) / mean is at most ``period_tolerance``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.exceptions import ConfigError
from envs.robot._lie_kernels import jit
from envs.robot.scene import SceneConfig, SurfaceSpec, TargetSpec
from envs.tasks.base import TASK_GPMDS, Intent, StartBoxConfig, Task, TeacherConfig
from envs.tasks.paths import ReferencePath
from lmds.settings import GPMDSSettings

__all__ = ["Polish", "PolishConfig", "default_config"]


POLISH_TEACHER = TeacherConfig(speed=0.10, correction_time=8.0, budget=24.0)
POLISH_GPMDS = TASK_GPMDS.replace(lengthscale=0.03)


@dataclass(frozen=True)
class PolishConfig(StartBoxConfig):
    """Geometry and settings of ``polish-v1`` (world frame, [m], [s], [rad]).

    Attributes (beyond :class:`envs.tasks.base.StartBoxConfig`, whose start box and
    evaluation starts get this task's defaults):
        surface_center: (x, y) of the surface's centre [m].
        surface_top: height of the surface's top [m].
        surface_half_size: (x, y) half extents of the surface [m].
        surface_thickness: thickness of the surface slab [m].
        tool_offset: height of the pattern plane above the surface [m] (the tool's length).
        spot: (x, y) of the polishing spot, the attractor [m].
        pattern_semi_axes: the ellipse's semi-axes (a, b) [m].
        pattern_yaw: the ellipse's orientation (a axis from world x) [rad].
        pattern_direction: +1 counter-clockwise about +z, -1 clockwise.
        engage_time: the teacher judges the deviation from the pattern from this episode
            time on [s].
        transient_time: cycles before this time do not count [s].
        n_cycles: consecutive good cycles needed.
        cycle_tolerance: largest distance to the ellipse within a good cycle [m].
        height_tolerance: largest distance to the pattern plane within a good cycle [m].
        period_tolerance: largest (max - min) / mean of the periods of the good cycles.
    """

    time_limit: float = 24.0
    teacher: TeacherConfig = POLISH_TEACHER
    gpmds: GPMDSSettings = POLISH_GPMDS
    surface_center: tuple[float, float] = (0.58, 0.0)
    surface_top: float = 0.19
    surface_half_size: tuple[float, float] = (0.12, 0.15)
    surface_thickness: float = 0.01
    tool_offset: float = 0.01
    spot: tuple[float, float] = (0.58, 0.0)
    pattern_semi_axes: tuple[float, float] = (0.05, 0.03)
    pattern_yaw: float = 0.0
    pattern_direction: int = 1
    engage_time: float = 2.0
    transient_time: float = 3.0
    n_cycles: int = 5
    cycle_tolerance: float = 0.01
    height_tolerance: float = 0.003
    period_tolerance: float = 0.1
    train_start_center: tuple[float, float, float] = (0.57, 0.01, 0.29)
    train_start_half_size: tuple[float, float, float] = (0.015, 0.015, 0.01)
    eval_starts: tuple[tuple[float, float, float], ...] = (
        (0.545, 0.01, 0.29),
        (0.595, 0.01, 0.29),
        (0.57, -0.015, 0.29),
        (0.57, 0.035, 0.29),
        (0.57, 0.01, 0.31),
        (0.60, -0.02, 0.27),
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        self._require_positive(
            "surface_thickness",
            "tool_offset",
            "cycle_tolerance",
            "height_tolerance",
            "period_tolerance",
        )
        if min(self.pattern_semi_axes) <= 0 or min(self.surface_half_size) <= 0:
            raise ConfigError("pattern_semi_axes and surface_half_size must be positive")
        if self.pattern_direction not in (-1, 1):
            raise ConfigError(f"pattern_direction must be 1 or -1, got {self.pattern_direction}")
        if self.n_cycles < 1:
            raise ConfigError(f"n_cycles must be >= 1, got {self.n_cycles}")
        if min(self.pattern_semi_axes) <= self.gpmds.min_attractor_distance:
            raise ConfigError(
                "the pattern must encircle the attractor outside gpmds.min_attractor_distance "
                f"({self.gpmds.min_attractor_distance} m); got semi-axes "
                f"{self.pattern_semi_axes}"
            )
        # GP-MDS can only speed f up by kappa_max: where the pattern passes closest to the
        # spot the original DS is slowest, and the teacher's speed must stay within reach.
        b = min(self.pattern_semi_axes)
        needed = self.teacher.speed / min(self.ds_gain * b, self.ds_max_speed)
        if needed > self.gpmds.kappa_max:
            raise ConfigError(
                f"the pattern cannot be learned: at its minor semi-axis ({b} m) the original "
                f"DS moves at {min(self.ds_gain * b, self.ds_max_speed):.3f} m/s and the "
                f"teacher at {self.teacher.speed} m/s, a speed-up of {needed:.2f} > "
                f"gpmds.kappa_max ({self.gpmds.kappa_max}); need teacher.speed <= "
                "gpmds.kappa_max * min(ds_gain * b, ds_max_speed): a larger pattern, a "
                "slower teacher or a larger gpmds.kappa_max"
            )


def default_config() -> PolishConfig:
    """The default ``polish-v1`` config."""
    return PolishConfig()


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@jit
def _min_sqdist_2d(points: np.ndarray, u: float, w: float) -> float:
    """The smallest squared distance [m^2] from (u, w) to the rows of ``points`` (N, 2)."""
    best = np.inf
    for i in range(points.shape[0]):
        du = points[i, 0] - u
        dw = points[i, 1] - w
        d2 = du * du + dw * dw
        if d2 < best:
            best = d2
    return best


class PolishTracker:
    """Counts cycles about the spot and checks them against the pattern."""

    def __init__(self, task: Any) -> None:
        c = task.config
        self.c = c
        self.center = task.attractor
        self.e1, self.e2 = task.axes
        self.normal = task.normal
        self.a, self.b = task.semi_axes
        self.direction = task.direction
        self.pts2 = task.pattern_2d
        self.success = False
        self.done = False
        self.failure = ""
        self.cycles: list[dict[str, float]] = []
        self.run: list[float] = []
        self.success_run: list[dict[str, float]] = []
        self._phase: float | None = None
        self._progress = 0.0
        self._cycle_start: tuple[float, float] | None = None
        self._err = 0.0
        self._herr = 0.0

    def _pattern_distance(self, u: float, w: float) -> float:
        return math.sqrt(_min_sqdist_2d(self.pts2, u, w))

    def update(self, t: float, x: np.ndarray, v: np.ndarray, contact: bool) -> None:
        c = self.c
        r = x - self.center
        u = float(r @ self.e1)
        w = float(r @ self.e2)
        h = float(r @ self.normal)
        phase = math.atan2(w / self.b, u / self.a)
        if self._phase is not None:
            self._progress += _wrap(phase - self._phase) * self.direction
        self._phase = phase
        if t < c.transient_time:
            return
        if self._cycle_start is None:
            self._cycle_start = (t, self._progress)
            self._begin_cycle()
        self._sample(t, self._pattern_distance(u, w), h)
        t0, p0 = self._cycle_start
        if self._progress - p0 >= 2.0 * math.pi:
            cycle = self._cycle(t - t0)
            self.cycles.append(cycle)
            good = self._good(cycle)
            self.run = [*self.run, t - t0] if good else []
            self._cycle_start = (t, self._progress)
            self._begin_cycle()
            if len(self.run) >= c.n_cycles:
                periods = np.array(self.run[-c.n_cycles :])
                if (periods.max() - periods.min()) / periods.mean() <= c.period_tolerance:
                    self.success = True
                    self.done = True
                    self.success_run = self.cycles[-c.n_cycles :]

    def _begin_cycle(self) -> None:
        """Reset the per-cycle maxima."""
        self._err = self._herr = 0.0

    def _sample(self, t: float, d: float, h: float) -> None:
        """One step in a counted cycle: distance ``d`` to the ellipse in the plane and
        height ``h`` above it [m]."""
        self._err = max(self._err, math.hypot(d, h))
        self._herr = max(self._herr, abs(h))

    def _cycle(self, period: float) -> dict[str, float]:
        """The record of the cycle just closed."""
        return {"period_s": period, "max_error_m": self._err, "max_height_error_m": self._herr}

    def _good(self, cycle: dict[str, float]) -> bool:
        """Whether a closed cycle is good."""
        c = self.c
        return cycle["max_error_m"] <= c.cycle_tolerance and (
            cycle["max_height_error_m"] <= c.height_tolerance
        )

    def metrics(self) -> dict[str, Any]:
        good_run = self.success_run or self.cycles[-self.c.n_cycles :]
        periods = [cy["period_s"] for cy in good_run]
        return {
            "cycles": len(self.cycles),
            "good_cycles_in_a_row": len(self.run),
            "period_s": float(np.mean(periods)) if periods else None,
            "period_spread": float((max(periods) - min(periods)) / np.mean(periods))
            if periods
            else None,
            "max_error_m": max((cy["max_error_m"] for cy in good_run), default=None),
            "max_height_error_m": max((cy["max_height_error_m"] for cy in good_run), default=None),
        }


class Polish(Task):
    """``polish-v1`` (default arm: KUKA; runs on both)."""

    name = "polish-v1"
    default_arm = "kuka"
    config_class = PolishConfig
    config: PolishConfig

    def _build(self) -> None:
        c = self.config
        self.plane_z = c.surface_top + c.tool_offset
        self.attractor = np.array([c.spot[0], c.spot[1], self.plane_z])
        self.normal = np.array([0.0, 0.0, 1.0])
        self.semi_axes = tuple(c.pattern_semi_axes)
        self.direction = c.pattern_direction
        cy, sy = math.cos(c.pattern_yaw), math.sin(c.pattern_yaw)
        self.axes = (np.array([cy, sy, 0.0]), np.array([-sy, cy, 0.0]))
        a, b = c.pattern_semi_axes
        phi = np.linspace(0.0, 2.0 * math.pi, 360, endpoint=False) * c.pattern_direction
        self.pattern_2d = np.stack([a * np.cos(phi), b * np.sin(phi)], axis=1)
        e1, e2 = self.axes
        self.pattern = (
            self.attractor
            + self.pattern_2d[:, :1] * e1[None, :]
            + self.pattern_2d[:, 1:] * e2[None, :]
        )

    def _validate(self) -> None:
        super()._validate()
        self.check_points(self.pattern, "a point of the pattern")
        c = self.config
        lo = np.asarray(c.surface_center) - np.asarray(c.surface_half_size)
        hi = np.asarray(c.surface_center) + np.asarray(c.surface_half_size)
        if np.any(self.pattern[:, :2] < lo) or np.any(self.pattern[:, :2] > hi):
            raise ConfigError("the pattern must lie over the surface")
        lowest_train = c.train_start_center[2] - c.train_start_half_size[2]
        lows = [*(float(z) for z in self.eval_starts()[:, 2]), lowest_train]
        if min(lows) <= c.surface_top + 0.02:
            raise ConfigError(
                f"a start at z = {min(lows):.3f} m is inside or within 2 cm of the surface "
                f"(top at {c.surface_top} m)"
            )

    def scene_config(self) -> SceneConfig:
        c = self.config
        surface = SurfaceSpec(
            pos=(c.surface_center[0], c.surface_center[1], c.surface_top - c.surface_thickness / 2),
            size=(c.surface_half_size[0], c.surface_half_size[1], c.surface_thickness / 2),
        )
        return SceneConfig(
            arm=self.arm,
            surface=surface,
            targets=(TargetSpec("spot", tuple(self.attractor), radius=0.005),),
        )

    def original_ds(self) -> Any:
        from lmds import LinearDS

        c = self.config
        return LinearDS(self.attractor, gain=c.ds_gain, max_speed=c.ds_max_speed)

    def intent(self, start: np.ndarray) -> Intent:
        return Intent(
            ReferencePath(self.pattern, closed=True),
            engage_after=self.config.engage_time,
        )

    def tracker(self, start: np.ndarray) -> PolishTracker:
        return PolishTracker(self)

    def geometry(self) -> dict[str, Any]:
        c = self.config
        return {
            "target": self.attractor.tolist(),
            "surface": {
                "center": [*c.surface_center, c.surface_top - c.surface_thickness / 2],
                "size": [*c.surface_half_size, c.surface_thickness / 2],
            },
            "pattern": self.pattern[::4].tolist(),
            "obstacles": [],
        }
