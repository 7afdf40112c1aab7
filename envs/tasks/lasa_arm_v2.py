"""``lasa-arm-v2``: the handwriting experiment taught incrementally, from the original DS alone.

The shape's demonstrations are mapped onto the plane as in ``lasa-arm-v1``
(:mod:`envs.tasks.lasa_plane`), but the planar model starts with **nothing learned**: the
policy is the linear original DS ``f(p) = -ds_gain p`` (a straight line to the
attractor). The teacher draws the shape: its intent from a training start is the start
followed by the whole mapped training demonstration the start was drawn from, and its
corrections (mapped into the plane) are all the model learns, episode by episode.

Shape: drawn per seed, uniformly from the 30 LASA shapes, by a generator of its own seeded
with ``[0x4C415341, seed]`` (so the same seed gives the same shape on both arms);
``shape=NAME`` fixes it. The result's ``geometry`` records it.

Starts (in the plane, normalised units mapped to the world):

- training: the first point of a training demo (0-4) plus a uniform in-plane offset of up
  to ``train_start_noise`` per axis (the training start region is the union of these five
  squares); the first demo is drawn with the run's generator, the next ones follow in
  farthest-first order of their first points, cycling;
- evaluation: the protocol's ``ood_ring`` starts (lasa-rollouts-v4): for demo ``i``, 4
  points ``x_i[0] + r L (cos t, sin t)``, ``t = 2 pi i / 7 + {0, 1, 2, 3} pi / 2``, at
  ``r = eval_ring_fraction`` (the protocol's 0.0625 by default) of the motion extent L;
  each start's reference is demo ``i``. Candidates are taken in the order of the held-out
  demos 5 and 6 first (never drawn by the teacher), then demos 0-4, each ring in the
  protocol's order; those closer than ``min_start_separation`` to the training start
  region are dropped, and the first ``n_eval_starts`` kept are the evaluation set (the
  result's ``geometry`` lists them, their reference demos and the smallest separation);
  fewer candidates left is a ConfigError.

Success (:class:`ShapeTracker`): the end effector comes within ``success_tolerance`` of the
attractor, and, against the start's reference (the start, then the whole reference demo),
both divided by the shape's extent in the world (``L s``, the diagonal of the mapped
demos' bounding box): the drawn path's two-sided mean distance
(:func:`lmds.metrics.symmetric_mean_distance`, 200 arc-length samples each) is at most
``shape_tolerance``, and the largest distance from the reference to the path
(:func:`lmds.metrics.reference_gap`) at most ``gap_tolerance``. A path that skips part of
the shape fails on the second even where the mean is diluted by the part it draws.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.exceptions import ConfigError
from envs.tasks.base import Intent, TeacherConfig
from envs.tasks.lasa_plane import ArrivalTracker, LasaPlaneConfig, LasaPlaneTask, PlanarPolicy
from envs.tasks.paths import ReferencePath, densify
from lmds.settings import GPMDSSettings

__all__ = [
    "LasaArmV2",
    "LasaArmV2Config",
    "ShapeTracker",
    "default_config",
    "draw_shape",
    "farthest_first",
    "ring_starts",
]

SHAPE_STREAM = 0x4C415341
"""First word of the shape generator's seed ("LASA"); the second is the run's seed."""


_TEACHER = TeacherConfig(tolerance=0.015, speed=0.08, correction_time=15.0, budget=20.0)
_GPMDS = GPMDSSettings(lengthscale=0.25)


@dataclass(frozen=True)
class LasaArmV2Config(LasaPlaneConfig):
    """Settings of ``lasa-arm-v2`` (world frame, [m], [s]).

    Attributes (beyond :class:`envs.tasks.lasa_plane.LasaPlaneConfig`):
        shape: the LASA shape, one of :data:`lmds.lasa.NAMES`, or ``""`` (the default):
            drawn per seed from the 30.
        gpmds: the planar GP-MDS settings; lengthscale 0.25 in normalised units (the
            LASA benchmark's is 0.15), so that corrections made from the training
            starts reach the evaluation ring.
        train_start_noise: largest in-plane offset of a training start per axis [m].
        eval_ring_fraction: radius of the evaluation ring around each demo's first
            point, a fraction of the motion extent L (protocol ood_ring: 0.0625).
        min_start_separation: smallest in-plane distance between an evaluation start
            and the training start region [m]; closer ring points are dropped.
        n_eval_starts: evaluation starts (the first ring points kept, held-out demos'
            first).
        success_tolerance: distance to the attractor that counts as reached [m].
        shape_tolerance: largest two-sided mean distance between the drawn path and the
            start's reference, as a fraction of the shape's extent in the world.
        gap_tolerance: largest distance from a point of the reference to the drawn path
            (the part of the shape it missed), as a fraction of the shape's extent.
        min_episodes: training episodes run before the first that succeeds without an
            absorbed correction can end the loop (10: the starts cycle through the five
            training demos, so each is shown twice).
    """

    time_limit: float = 25.0
    max_episodes: int = 15
    max_speed: float = 0.2
    teacher: TeacherConfig = _TEACHER
    shape: str = ""
    gpmds: GPMDSSettings = _GPMDS
    train_start_noise: float = 0.005
    eval_ring_fraction: float = 0.0625
    min_start_separation: float = 0.008
    n_eval_starts: int = 6
    success_tolerance: float = 0.01
    shape_tolerance: float = 0.075
    gap_tolerance: float = 0.15
    min_episodes: int = 10

    allow_drawn_shape = True

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_plane(
            (
                "eval_ring_fraction",
                "min_start_separation",
                "success_tolerance",
                "shape_tolerance",
                "gap_tolerance",
            )
        )
        self._require_nonnegative("train_start_noise")
        if not 1 <= self.min_episodes <= self.max_episodes:
            raise ConfigError(
                f"min_episodes must be in 1..max_episodes ({self.max_episodes}), "
                f"got {self.min_episodes}; lower it with --set min_episodes=N"
            )
        if not 1 <= self.n_eval_starts <= 28:
            raise ConfigError(
                f"n_eval_starts must be in 1..28 (28 ring points), got {self.n_eval_starts}"
            )


def default_config() -> LasaArmV2Config:
    """The default ``lasa-arm-v2`` config."""
    return LasaArmV2Config()


def draw_shape(seed: int) -> str:
    """The shape of ``seed``: uniform over :data:`lmds.lasa.NAMES` (its own generator)."""
    from lmds import lasa

    rng = np.random.default_rng([SHAPE_STREAM, int(seed)])
    return lasa.NAMES[int(rng.integers(len(lasa.NAMES)))]


def ring_starts(first_points: np.ndarray, demos: tuple[int, ...], radius: float) -> np.ndarray:
    """The protocol's ring points around some demos' first points (normalised units).

    Args:
        first_points: every demo's first point, (7, 2).
        demos: the demos to ring (indices 0-6).
        radius: the ring radius (normalised units).

    Returns:
        (4 len(demos), 2): for demo ``i``, ``x_i[0] + radius (cos t, sin t)`` at
        ``t = 2 pi i / 7 + q pi / 2``, q = 0..3 (lasa-rollouts-v4 ``ood_ring``).
    """
    out = []
    for i in demos:
        phase = 2.0 * np.pi * i / 7
        for q in range(4):
            t = phase + q * np.pi / 2.0
            out.append(first_points[i] + radius * np.array([np.cos(t), np.sin(t)]))
    return np.array(out)


def farthest_first(points: np.ndarray, first: int) -> list[int]:
    """All indices of ``points`` (N, d) in greedy farthest-point order from ``first``.

    Each next index is the point farthest from the nearest already chosen one (ties: the
    lowest index).
    """
    chosen = [int(first)]
    nearest = np.linalg.norm(points - points[first], axis=1)
    while len(chosen) < len(points):
        nearest[chosen] = -1.0
        j = int(np.argmax(nearest))
        chosen.append(j)
        nearest = np.minimum(nearest, np.linalg.norm(points - points[j], axis=1))
    return chosen


def square_distance(points: np.ndarray, centers: np.ndarray, half: float) -> np.ndarray:
    """Distance from each point (N, 2) to the nearest of the squares of half size ``half``
    centred on ``centers`` (M, 2), axis-aligned (the same unit as the inputs), (N,)."""
    excess = np.maximum(np.abs(points[:, None, :] - centers[None, :, :]) - half, 0.0)
    return np.linalg.norm(excess, axis=2).min(axis=1)


class ShapeTracker(ArrivalTracker):
    """Reaching the attractor, then the drawn path's two-sided distance to its reference."""

    def __init__(self, task: LasaArmV2, reference: np.ndarray) -> None:
        super().__init__(task, reference)
        self.sym: float | None = None
        self.gap: float | None = None

    def _judge(self) -> str:
        c, e = self.task.config, self.task.extent
        if self.sym is None or self.sym / e > c.shape_tolerance:
            return "path too far from the reference demonstration"
        if self.gap is None or self.gap / e > c.gap_tolerance:
            return "path missed part of the reference demonstration"
        return ""

    def _score(self) -> None:
        from lmds.metrics import reference_gap, symmetric_mean_distance

        path = np.array(self.path)
        if len(path) < 2:
            return
        self.sym = symmetric_mean_distance(path, self.reference)
        self.gap = reference_gap(path, self.reference)

    def metrics(self) -> dict[str, Any]:
        if self.sym is None:
            self._score()
        e = self.task.extent
        return {
            "final_distance_m": self.final_distance,
            "symmetric_distance_m": self.sym,
            "symmetric_distance_rel": None if self.sym is None else self.sym / e,
            "reference_gap_m": self.gap,
            "reference_gap_rel": None if self.gap is None else self.gap / e,
        }


class LasaArmV2(LasaPlaneTask):
    """``lasa-arm-v2`` (default arm: KUKA; runs on both): taught from the original DS."""

    name = "lasa-arm-v2"
    default_arm = "kuka"
    config_class = LasaArmV2Config
    config: LasaArmV2Config

    def _build(self) -> None:
        from lmds import lasa

        c = self.config
        self.shape = c.shape or draw_shape(self.seed)
        self._map(self.shape)
        self.extent = float(self.motion.extent * self.scale)
        firsts = self.motion.positions[:, 0]  # (7, 2), normalised
        order = (*lasa.HELDOUT_DEMOS, *lasa.TRAIN_DEMOS)
        ring = ring_starts(firsts, order, c.eval_ring_fraction * self.motion.extent)
        demo_of = np.repeat(np.asarray(order), 4)
        train_firsts = firsts[list(lasa.TRAIN_DEMOS)]
        sep = square_distance(ring, train_firsts, c.train_start_noise / self.scale) * self.scale
        keep = np.flatnonzero(sep >= c.min_start_separation)[: c.n_eval_starts]
        if keep.size < c.n_eval_starts:
            raise ConfigError(
                f"lasa-arm-v2 shape {self.shape}: only {keep.size} of the 28 ring points lie "
                f"at least min_start_separation={c.min_start_separation} m from the training "
                f"starts (n_eval_starts={c.n_eval_starts}); lower n_eval_starts, "
                "train_start_noise or min_start_separation, or widen eval_ring_fraction"
            )
        self._eval = np.array([self._to_world(p) for p in ring[keep]])
        self._eval_demo = demo_of[keep]
        self.eval_separation = sep[keep]
        self.restart()

    def restart(self) -> None:
        """Start the training schedule again: the next start draws the first demo."""
        self._train_demo: dict[bytes, int] = {}
        self._train_order: list[int] = []
        self._train_count = 0

    def _validate(self) -> None:
        from lmds import lasa

        h = self.config.train_start_noise
        corners = np.array([[a, b] for a in (-h, h) for b in (-h, h)])
        train = self.demos_world[list(lasa.TRAIN_DEMOS), 0]
        pts = (train[:, None, :] + (corners @ self.basis.T)[None]).reshape(-1, 3)
        self.check_points(self.demo_points, "a point of the mapped demonstrations")
        self.check_points(self.eval_starts(), "an evaluation start")
        self.check_points(pts, "a training start")

    def make_policy(self) -> PlanarPolicy:
        """The planar GP-MDS with nothing learned (the original DS)."""
        return self.make_learner()[0]

    def make_learner(
        self, name: str = "gpmds", settings: dict[str, Any] | None = None
    ) -> tuple[PlanarPolicy, dict[str, Any]]:
        """The planar model as learner ``name`` (2-D, normalised units) with nothing
        learned, drawn on the task's plane; it learns only the teacher's corrections,
        projected into the plane (see :meth:`Task.make_learner`)."""
        return self._planar_learner(name, settings, ())

    def training_start(self, rng: np.random.Generator) -> np.ndarray:
        """The first point of the next training demo plus an in-plane offset, (3,) [m].

        The first call draws the first demo; the demos then follow in farthest-first
        order (:func:`farthest_first`), cycling after the fifth, so the teacher shows the
        most different starts first (on a shape with two groups of starts, the second
        episode starts in the other group).
        """
        from lmds import lasa

        if not self._train_order:
            first = int(rng.integers(0, len(lasa.TRAIN_DEMOS)))
            firsts = self.motion.positions[list(lasa.TRAIN_DEMOS), 0]
            self._train_order = [lasa.TRAIN_DEMOS[i] for i in farthest_first(firsts, first)]
        demo = self._train_order[self._train_count % len(self._train_order)]
        self._train_count += 1
        offset = rng.uniform(-1.0, 1.0, 2) * self.config.train_start_noise
        start = self.demos_world[demo, 0] + self.basis @ offset
        self._train_demo[start.tobytes()] = demo
        return start

    def eval_starts(self) -> np.ndarray:
        """The evaluation ring starts, (n_eval_starts, 3) [m]."""
        return self._eval.copy()

    def reference_demo(self, start: np.ndarray) -> int:
        """The demo a start is judged against: the drawn training demo, the ring's
        held-out demo, else (any other start) the demo whose first point is nearest."""
        start = np.asarray(start, dtype=float)
        demo = self._train_demo.get(start.tobytes())
        if demo is not None:
            return demo
        d = np.linalg.norm(self._eval - start, axis=1)
        if d.size and float(d.min()) < 1e-9:
            return int(self._eval_demo[int(np.argmin(d))])
        return int(np.argmin(np.linalg.norm(self.demos_world[:, 0] - start, axis=1)))

    def reference(self, start: np.ndarray) -> np.ndarray:
        """The start, then its whole reference demo, (1001, 3) [m]."""
        start = np.asarray(start, dtype=float)
        return np.vstack([start, self.demos_world[self.reference_demo(start)]])

    def intent(self, start: np.ndarray) -> Intent:
        return Intent(ReferencePath(densify(self.reference(start), 0.002)))

    def tracker(self, start: np.ndarray) -> ShapeTracker:
        return ShapeTracker(self, self.reference(start))

    def geometry(self) -> dict[str, Any]:
        return {
            "target": self.attractor.tolist(),
            "shape": self.shape,
            "shape_drawn": not self.config.shape,
            "scale_m_per_unit": self.scale,
            "extent_m": self.extent,
            "demonstrations": self.demos_world[:, ::20].tolist(),
            "eval_starts": self._eval.tolist(),
            "eval_reference_demos": self._eval_demo.tolist(),
            "eval_min_separation_m": float(self.eval_separation.min()),
            "obstacles": [],
        }
