"""``lasa-arm-v1``: a LASA handwriting shape drawn by the end effector on a vertical plane.

Mapping: the 7 demonstrations of the shape, in the LASA protocol's normalised units
(attractor at the origin, :mod:`lmds.lasa`), are scaled by one factor ``s`` so that their
joint bounding box is ``size`` wide (and at most ``max_height`` tall), centred on
``plane_center``, with the shape's first axis along ``plane_u`` and its second along
``plane_v``: ``x = plane_center + s * E (p - box_centre)``, ``E = [plane_u, plane_v]``.
Velocities map with ``demo_speed`` [m/s per normalised unit] (the mapping and the planar
policy are :mod:`envs.tasks.lasa_plane`'s, shared with ``lasa-arm-v2``). v1 is frozen: its
reference run (``tests/envs/test_reference_runs.py``) pins it figure for figure.

The policy is GP-MDS in the plane, in normalised units, with the LASA benchmark's
settings (:class:`lmds.lasa_benchmark.LasaSettings`: linear original DS, the same
hyperparameters), learned from the training demos 0-4 (200 samples each) before the first
episode; off the plane a linear law pulls the end effector back (``normal_gain``).
Corrections by the teacher are mapped into the plane and added to the same model.

Starts: training episodes start at the first point of a training demo (drawn with the
run's generator) plus a uniform in-plane offset of up to ``train_start_noise``;
evaluation starts at the first points of the held-out demos 5 and 6 and at the first
``n_protocol_starts`` in-distribution starts of protocol lasa-rollouts-v4.

Success: the end effector comes within ``success_tolerance`` of the attractor within the
time limit, and the drawn path's mean distance to the demonstrations
(:func:`lmds.metrics.mean_reference_distance` against the points of all 7 mapped demos,
100 arc-length samples) is at most ``path_tolerance``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.exceptions import ConfigError
from envs.tasks.base import Intent, TeacherConfig
from envs.tasks.lasa_plane import ArrivalTracker, LasaPlaneConfig, LasaPlaneTask, PlanarPolicy
from envs.tasks.paths import ReferencePath

__all__ = ["LasaArm", "LasaArmConfig", "PlanarPolicy", "default_config"]


_TEACHER = TeacherConfig(tolerance=0.02, speed=0.08)


@dataclass(frozen=True)
class LasaArmConfig(LasaPlaneConfig):
    """Geometry and settings of ``lasa-arm-v1`` (world frame, [m], [s]).

    Attributes (beyond :class:`envs.tasks.lasa_plane.LasaPlaneConfig`, which holds the
    shape, the plane and the planar model's ``gpmds.*`` settings):
        train_start_noise: largest in-plane offset of a training start [m].
        n_protocol_starts: protocol ID starts added to the evaluation set.
        success_tolerance: distance to the attractor that counts as converged [m].
        path_tolerance: largest mean distance of the drawn path to the demos [m].
    """

    time_limit: float = 15.0
    max_episodes: int = 4
    max_speed: float = 0.2
    teacher: TeacherConfig = _TEACHER
    train_start_noise: float = 0.005
    n_protocol_starts: int = 4
    success_tolerance: float = 0.01
    path_tolerance: float = 0.015

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_plane(("success_tolerance", "path_tolerance"))
        if self.train_start_noise < 0 or self.n_protocol_starts < 0:
            raise ConfigError("train_start_noise and n_protocol_starts must be >= 0")


def default_config() -> LasaArmConfig:
    """The default ``lasa-arm-v1`` config."""
    return LasaArmConfig()


class LasaTracker(ArrivalTracker):
    """Convergence to the attractor, then the drawn path against the demonstrations."""

    def __init__(self, task: LasaArm, reference: np.ndarray) -> None:
        super().__init__(task, reference)
        self.mrd: float | None = None
        self.dtw: float | None = None

    def _judge(self) -> str:
        if self.mrd is not None and self.mrd <= self.task.config.path_tolerance:
            return ""
        return "path too far from the demonstrations"

    def _score(self) -> None:
        from lmds.metrics import dtw_distance, mean_reference_distance

        path = np.array(self.path)
        if len(path) < 2:
            return
        self.mrd = mean_reference_distance(path, self.task.demo_points)
        self.dtw = dtw_distance(path, self.reference)

    def metrics(self) -> dict[str, Any]:
        if self.mrd is None:
            self._score()
        return {
            "final_distance_m": self.final_distance,
            "mean_reference_distance_m": self.mrd,
            "dtw_m": self.dtw,
        }


class LasaArm(LasaPlaneTask):
    """``lasa-arm-v1`` (default arm: KUKA; runs on both)."""

    name = "lasa-arm-v1"
    default_arm = "kuka"
    config_class = LasaArmConfig
    config: LasaArmConfig

    def _build(self) -> None:
        from lmds import lasa

        c = self.config
        self._map(c.shape)
        starts = lasa.protocol_starts(c.shape)
        idx = np.flatnonzero(starts.is_id)[: c.n_protocol_starts]
        self._protocol = [self._to_world(starts.positions[i]) for i in idx]

    def _validate(self) -> None:
        self.check_points(self.demo_points, "a point of the mapped demonstrations")
        self.check_points(self.eval_starts(), "an evaluation start")
        self.check_points(self.demos_world[:5, 0], "a training start")

    def make_policy(self) -> PlanarPolicy:
        """The planar GP-MDS learned from the training demos 0-4 (200 samples each)."""
        return self.make_learner()[0]

    def make_learner(
        self, name: str = "gpmds", settings: dict[str, Any] | None = None
    ) -> tuple[PlanarPolicy, dict[str, Any]]:
        """The planar model as learner ``name`` (2-D, normalised units) learned from the
        training demos 0-4, drawn on the task's plane; see :meth:`Task.make_learner`.

        The learner is the planar model's: its settings are in normalised LASA units and
        it learns from the demos, then from the corrections projected into the plane.
        """
        from lmds import lasa

        return self._planar_learner(name, settings, lasa.TRAIN_DEMOS)

    def training_start(self, rng: np.random.Generator) -> np.ndarray:
        demo = int(rng.integers(0, 5))
        offset = rng.uniform(-1.0, 1.0, 2) * self.config.train_start_noise
        return self.demos_world[demo, 0] + self.basis @ offset

    def eval_starts(self) -> np.ndarray:
        held = [self.demos_world[5, 0], self.demos_world[6, 0]]
        return np.array(held + self._protocol)

    def _reference(self, start: np.ndarray) -> np.ndarray:
        """The suffix of the demo nearest to ``start``, from its nearest sample, (K, 3)."""
        d = np.linalg.norm(self.demos_world - start, axis=2)  # (7, 1000)
        demo, sample = np.unravel_index(int(np.argmin(d)), d.shape)
        ref = self.demos_world[demo, sample:]
        if len(ref) < 2:
            ref = self.demos_world[demo, -2:]
        return np.vstack([start, ref])

    def intent(self, start: np.ndarray) -> Intent:
        return Intent(ReferencePath(self._reference(np.asarray(start, dtype=float))))

    def tracker(self, start: np.ndarray) -> LasaTracker:
        return LasaTracker(self, self._reference(np.asarray(start, dtype=float)))

    def geometry(self) -> dict[str, Any]:
        return {
            "target": self.attractor.tolist(),
            "shape": self.config.shape,
            "scale_m_per_unit": self.scale,
            "demonstrations": self.demos_world[:, ::20].tolist(),
            "obstacles": [],
        }
