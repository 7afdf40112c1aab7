"""The result of one run of the teaching loop: :class:`RunResult`, and its JSON format.

A run is teacher-corrected training episodes until the loop converges (or
``max_episodes``), then the held-out evaluation. Words, as everywhere in the project:

- an episode's ``success`` is the task's criterion for that episode;
- the run ``converged`` when a training episode succeeded with no correction the learner
  absorbed (after ``min_episodes``); ``episodes_to_convergence`` counts the episodes up
  to and including that one;
- the run is ``solved`` when it converged and at least
  :data:`envs.teaching.loop.SOLVED_EVALUATION_RATE` of its held-out evaluation episodes
  succeeded.

The JSON document (:meth:`RunResult.to_dict`) carries ``result_version``
(:data:`RESULT_VERSION`). Version 1 documents (no ``result_version``) had a run-level
``success`` equal to ``converged`` and ``episodes_to_success`` for
``episodes_to_convergence``; :func:`upgrade` reads them as version 2.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

__all__ = ["RESULT_VERSION", "RunResult", "upgrade"]

RESULT_VERSION = 2
"""The version of the run result's JSON format this code writes."""


@dataclass(frozen=True)
class RunResult:
    """Everything one run measured (units in the field names: ``_s`` seconds).

    Attributes:
        task, arm, seed, teacher, learner: what ran.
        learner_settings: the learner's resolved settings (JSON-able).
        config: the task config as JSON-able values (nested ``gpmds`` and ``teacher``).
        geometry: the task's drawn geometry (JSON-able).
        converged: see the module docstring.
        solved: see the module docstring.
        episodes_to_convergence: training episodes to convergence, or None.
        unabsorbed_corrections: corrections that added no point, over the training.
        correction_time_s: the teacher's correction time over the training [s].
        points_kept: the learner's kept pairs at the end.
        metrics: the evaluation's task metrics (``eval_<key>_mean`` / ``_max``) and the
            training's counts.
        evaluation_success_rate: fraction of held-out evaluation episodes that succeeded.
        episodes: one summary per training episode.
        evaluation: one summary per evaluation episode.
        timings: wall-clock and simulated times, real-time factors.
        versions: the installed versions of the project and its dependencies.
    """

    task: str
    arm: str
    seed: int
    teacher: str
    learner: str
    learner_settings: dict[str, Any]
    config: dict[str, Any]
    geometry: dict[str, Any]
    converged: bool
    solved: bool
    episodes_to_convergence: int | None
    unabsorbed_corrections: int
    correction_time_s: float
    points_kept: int
    metrics: dict[str, Any]
    evaluation_success_rate: float
    episodes: list[dict[str, Any]]
    evaluation: list[dict[str, Any]]
    timings: dict[str, Any]
    versions: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """The JSON document: ``result_version`` first, then the fields in order."""
        out: dict[str, Any] = {"result_version": RESULT_VERSION}
        out.update((f.name, getattr(self, f.name)) for f in dataclasses.fields(self))
        return out


def upgrade(doc: dict[str, Any]) -> dict[str, Any]:
    """A run result document in the current format (a copy if it had to change).

    Version 1 (no ``result_version``): the run-level ``success`` (always equal to
    ``converged``) is dropped and ``episodes_to_success`` becomes
    ``episodes_to_convergence``. A document of the current version is returned as is.
    """
    if doc.get("result_version", 1) >= RESULT_VERSION:
        return doc
    out = {"result_version": RESULT_VERSION}
    for key, value in doc.items():
        if key == "success":
            out.setdefault("converged", bool(value))
        elif key == "episodes_to_success":
            out["episodes_to_convergence"] = value
        else:
            out[key] = value
    return out
