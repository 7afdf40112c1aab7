"""``reach-obstacle-v2``: the reach past a wall as a task distribution, one geometry per seed.

Each seed draws its own geometry from the config's documented ranges (world frame, [m]):
the target, the training start box (centre and half size), the wall's position along the
straight path (a fraction of the way from the start box's centre to the target) and
across it (a lateral offset), its half width, and its top, set a drawn margin above the
highest point at which a straight reach from any start (box corners and evaluation
starts) crosses the wall's plane, so that the straight motion of the original DS runs into
the wall. A draw is kept when it is feasible for **both** arms (every start, the target,
the intent's paths inside both tracking workspaces; starts at least
:data:`envs.tasks.base.FLANGE_RADIUS` from the wall; the target far enough beyond the wall
for the descent); otherwise the next draw of the same generator is tried, so the geometry
depends on the seed only (not on the arm). ``geometry_seed`` fixes the geometry across
runs with different seeds (the training starts and the noise still follow the run's seed).

Evaluation starts lie ``eval_offset`` (default 5 cm) outside the training box: along +-y,
+-z and two diagonals (+y +z, -y -z), each at a distance of at least ``eval_offset`` from
the box in the max norm.

The teacher's intent, the success criterion and the episode's end are those of
``reach-obstacle-v1`` (:mod:`envs.tasks.reach_obstacle_v1`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.exceptions import ConfigError
from envs.robot.controller import WORKSPACES
from envs.tasks.base import FLANGE_RADIUS, TASK_GPMDS, TaskConfig
from envs.tasks.reach_obstacle_v1 import ReachObstacle
from lmds.settings import GPMDSSettings

__all__ = [
    "ReachGeometry",
    "ReachObstacleV2",
    "ReachObstacleV2Config",
    "default_config",
    "draw_geometry",
    "segment_hits_box",
]

Range = tuple[float, float]

_RANGES = (
    "target_x",
    "target_y",
    "target_z",
    "start_x",
    "start_y",
    "start_z",
    "start_half_size",
    "wall_fraction",
    "wall_offset",
    "wall_half_width",
    "wall_top_margin",
)


_GPMDS = TASK_GPMDS.replace(lengthscale=0.07)


@dataclass(frozen=True)
class ReachObstacleV2Config(TaskConfig):
    """Ranges and settings of ``reach-obstacle-v2`` (world frame, [m], [s]).

    Each ``*`` range below is (low, high); a seed draws uniformly within it.

    Attributes (beyond :class:`envs.tasks.base.TaskConfig`; ``lengthscale`` defaults to
    7 cm here, not v1's 4 cm, so that corrections from the training box reach the
    evaluation starts 5 cm outside it):
        geometry_seed: seed of the geometry draw; negative (the default): the run's seed.
        target_x, target_y, target_z: the target's coordinates [m].
        start_x, start_y, start_z: the centre of the training start box [m].
        start_half_size: the half size of the (cubic) training start box [m].
        wall_fraction: where the wall's centre stands along the straight line from the
            start box's centre to the target, a fraction in (0, 1).
        wall_offset: the wall centre's offset across that line (to its left) [m].
        wall_half_width: half width of the wall across the line [m].
        wall_top_margin: height of the wall's top above the highest straight-line
            crossing of its plane from any start [m].
        wall_half_thickness: half thickness along the line [m] (fixed).
        eval_offset: distance of the evaluation starts outside the training box [m].
        target_clearance: smallest horizontal distance between the target and the wall [m]
            (room for the descent after the wall).
        intent_clearance: height of the intent above the wall's top [m].
        success_tolerance: end-effector distance to the target that counts as reached [m].
        max_draws: draws tried before giving up (ConfigError).
    """

    time_limit: float = 10.0
    gpmds: GPMDSSettings = _GPMDS
    geometry_seed: int = -1
    target_x: Range = (0.62, 0.69)
    target_y: Range = (-0.14, -0.06)
    target_z: Range = (0.18, 0.23)
    start_x: Range = (0.47, 0.52)
    start_y: Range = (0.06, 0.12)
    start_z: Range = (0.24, 0.28)
    start_half_size: Range = (0.01, 0.02)
    wall_fraction: Range = (0.4, 0.6)
    wall_offset: Range = (-0.02, 0.02)
    wall_half_width: Range = (0.08, 0.11)
    wall_top_margin: Range = (0.01, 0.04)
    wall_half_thickness: float = 0.02
    eval_offset: float = 0.05
    target_clearance: float = 0.06
    intent_clearance: float = 0.05
    success_tolerance: float = 0.01
    max_draws: int = 200

    def __post_init__(self) -> None:
        super().__post_init__()
        self._require_ranges(*_RANGES)
        if not (0.0 < self.wall_fraction[0] and self.wall_fraction[1] < 1.0):
            raise ConfigError(f"wall_fraction must lie in (0, 1), got {self.wall_fraction}")
        if self.start_half_size[0] < 0 or self.wall_top_margin[0] <= 0:
            raise ConfigError("start_half_size must be >= 0 and wall_top_margin > 0")
        if self.wall_half_width[0] <= 0:
            raise ConfigError("wall_half_width must be positive")
        self._require_positive(
            "wall_half_thickness",
            "eval_offset",
            "target_clearance",
            "intent_clearance",
            "success_tolerance",
        )
        if self.max_draws < 1:
            raise ConfigError(f"max_draws must be >= 1, got {self.max_draws}")


def default_config() -> ReachObstacleV2Config:
    """The default ``reach-obstacle-v2`` config."""
    return ReachObstacleV2Config()


@dataclass(frozen=True)
class ReachGeometry:
    """One drawn geometry (world frame, [m]).

    Attributes:
        target: (3,).
        start_center: centre of the training box, (3,).
        start_half_size: half size of the (cubic) box.
        wall_center: the wall box's centre, (3,) (it stands on the table).
        wall_half: the wall's half extents (thickness, width, height), (3,).
        yaw: the wall's yaw [rad] (across the start-centre-to-target heading).
        eval_starts: (M, 3).
        draws: how many draws it took (1 = the first was feasible).
    """

    target: np.ndarray
    start_center: np.ndarray
    start_half_size: float
    wall_center: np.ndarray
    wall_half: np.ndarray
    yaw: float
    eval_starts: np.ndarray
    draws: int

    @property
    def rotation(self) -> np.ndarray:
        """The wall's rotation (3, 3) (its local x along the path)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def box_corners(self) -> np.ndarray:
        """The 8 corners of the training start box, (8, 3)."""
        signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
        return self.start_center + self.start_half_size * signs

    def straight_starts(self) -> np.ndarray:
        """The starts whose straight reach must meet the wall: box corners and eval starts."""
        return np.vstack([self.box_corners(), self.eval_starts])


def _eval_starts(center: np.ndarray, half: float, offset: float) -> np.ndarray:
    r = half + offset
    dirs = np.array(
        [[0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0, 1, 1], [0, -1, -1]], dtype=float
    )
    return center + r * dirs


def segment_hits_box(
    a: np.ndarray, b: np.ndarray, center: np.ndarray, half: np.ndarray, rot: np.ndarray
) -> bool:
    """Whether the segment from ``a`` to ``b`` (each (3,) [m]) meets an oriented box.

    Args:
        a, b: the segment's ends, (3,) [m].
        center: the box's centre, (3,) [m].
        half: its half extents, (3,) [m].
        rot: its rotation, (3, 3) (columns: the box axes in the world).

    Returns:
        True if some point of the segment lies in the (closed) box (slab test).
    """
    p = (np.asarray(a, dtype=float) - center) @ rot
    q = (np.asarray(b, dtype=float) - center) @ rot
    d = q - p
    t0, t1 = 0.0, 1.0
    for k in range(3):
        if abs(d[k]) < 1e-15:
            if abs(p[k]) > half[k]:
                return False
            continue
        lo, hi = sorted(((-half[k] - p[k]) / d[k], (half[k] - p[k]) / d[k]))
        t0, t1 = max(t0, lo), min(t1, hi)
        if t0 > t1:
            return False
    return True


def _crossing_height(start: np.ndarray, target: np.ndarray, center: np.ndarray, n: np.ndarray):
    """Height at which the straight line start -> target crosses the plane through
    ``center`` with horizontal normal ``n`` (None if it does not)."""
    ds, dt = float((start - center) @ n), float((target - center) @ n)
    if ds * dt > 0 or ds == dt:
        return None
    w = ds / (ds - dt)
    return float(start[2] + w * (target[2] - start[2]))


def _feasible(c: ReachObstacleV2Config, g: ReachGeometry) -> bool:
    """Every start, the target and the intent's highest point inside both arms' boxes,
    the starts clear of the wall, the target far enough beyond it."""
    rot = g.rotation
    top = float(g.wall_center[2] + g.wall_half[2])
    peak = np.array([*g.wall_center[:2], top + c.intent_clearance])
    points = np.vstack([g.straight_starts(), g.target, peak])
    for ws in WORKSPACES.values():
        if not np.all(ws.contains(points)):
            return False
    local = (g.straight_starts() - g.wall_center) @ rot
    excess = np.linalg.norm(np.maximum(np.abs(local) - g.wall_half, 0.0), axis=1)
    if np.any(excess < FLANGE_RADIUS + 0.005):
        return False
    t_local = (g.target - g.wall_center) @ rot
    horizontal = np.maximum(np.abs(t_local[:2]) - g.wall_half[:2], 0.0)
    return bool(np.linalg.norm(horizontal) >= c.target_clearance)


def draw_geometry(c: ReachObstacleV2Config, seed: int) -> ReachGeometry:
    """The geometry of ``seed``: the first feasible draw of a generator seeded with it.

    Args:
        c: the config (its ranges).
        seed: the geometry's seed (``c.geometry_seed`` if set, else the run's).

    Raises:
        ConfigError: no feasible geometry within ``c.max_draws`` draws (ranges too wide
            or too tight for the arms' workspaces).
    """
    rng = np.random.default_rng([0x52454143, int(seed)])  # its own stream: "REAC", seed

    def u(r: Range) -> float:
        return float(rng.uniform(r[0], r[1]))

    for k in range(1, c.max_draws + 1):
        target = np.array([u(c.target_x), u(c.target_y), u(c.target_z)])
        center = np.array([u(c.start_x), u(c.start_y), u(c.start_z)])
        half = u(c.start_half_size)
        fraction, offset = u(c.wall_fraction), u(c.wall_offset)
        half_width, margin = u(c.wall_half_width), u(c.wall_top_margin)
        d = target - center
        yaw = math.atan2(d[1], d[0])
        along = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        left = np.array([-along[1], along[0], 0.0])
        foot = center + fraction * d + offset * left
        evals = _eval_starts(center, half, c.eval_offset)
        g0 = ReachGeometry(target, center, half, foot, np.zeros(3), yaw, evals, k)
        heights = [_crossing_height(s, target, foot, along) for s in g0.straight_starts()]
        if any(h is None for h in heights):
            continue
        top = max(heights) + margin  # type: ignore[type-var]
        wall_center = np.array([foot[0], foot[1], top / 2])
        wall_half = np.array([c.wall_half_thickness, half_width, top / 2])
        g = ReachGeometry(target, center, half, wall_center, wall_half, yaw, evals, k)
        if _feasible(c, g):
            return g
    raise ConfigError(
        f"no feasible reach-obstacle-v2 geometry for seed {seed} in {c.max_draws} draws: "
        "the ranges do not fit both arms' tracking workspaces with the starts 5 cm clear "
        "of the wall and the target target_clearance beyond it"
    )


class ReachObstacleV2(ReachObstacle):
    """``reach-obstacle-v2`` (default arm: WAM; runs on both): one geometry per seed."""

    name = "reach-obstacle-v2"
    default_arm = "wam"
    config_class = ReachObstacleV2Config  # type: ignore[assignment]
    config: ReachObstacleV2Config  # type: ignore[assignment]

    def _build(self) -> None:
        c = self.config
        seed = self.seed if c.geometry_seed < 0 else c.geometry_seed
        g = draw_geometry(c, seed)
        self.drawn = g
        top = float(g.wall_center[2] + g.wall_half[2])
        self._place(g.target, g.start_center, g.wall_center, top, g.wall_half[0], g.wall_half[1])

    def _validate(self) -> None:
        g = self.drawn
        self.check_points(g.box_corners(), "a training start", starts=True)
        self.check_points(self.eval_starts(), "an evaluation start", starts=True)
        self.check_points(self.target, "the target")

    def training_start(self, rng: np.random.Generator) -> np.ndarray:
        """A training start drawn uniformly from this seed's start box, (3,) [m]."""
        g = self.drawn
        return g.start_center + rng.uniform(-1.0, 1.0, 3) * g.start_half_size

    def eval_starts(self) -> np.ndarray:
        """The held-out starts, ``eval_offset`` outside the training box, (6, 3) [m]."""
        return self.drawn.eval_starts.copy()

    def geometry(self) -> dict[str, Any]:
        g = self.drawn
        out = super().geometry()
        out.update(
            {
                "geometry_seed": self.seed
                if self.config.geometry_seed < 0
                else self.config.geometry_seed,
                "draws": g.draws,
                "train_start_center": g.start_center.tolist(),
                "train_start_half_size": g.start_half_size,
                "eval_starts": g.eval_starts.tolist(),
                "wall_top": float(g.wall_center[2] + g.wall_half[2]),
            }
        )
        return out
