"""Perturbations in a recording: the external force as an arrow, a jumped target.

:class:`envs.outputs.rerun.hook.RerunHook` calls these from its ``perturbation`` and
``target_moved`` callbacks (:class:`envs.teaching.hooks.RunHook`).

Entities:
    world/perturbation/force     the force on the end effector while it acts: an arrow
                                 ending at the end effector, 1 mm per N
                                 (:data:`ARROW_M_PER_N`), labelled with its size; cleared
                                 at the first step without it
    world/perturbation/target    the target after a jump (a sphere, labelled)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["ARROW_M_PER_N", "PerturbationDrawing", "log_force", "log_target"]

ARROW_M_PER_N = 1e-3
"""Length of the force arrow per newton of force [m/N] (a 40 N push: 4 cm)."""

_FORCE = "world/perturbation/force"
_TARGET = "world/perturbation/target"


def log_force(rec: Any, ee: np.ndarray, force: np.ndarray) -> None:
    """Log the force (3,) [N] acting at the end effector ``ee`` (3,) [m]; zeros clear it."""
    import rerun as rr

    f = np.asarray(force, dtype=float)
    if not f.any():
        rec.log(_FORCE, rr.Clear(recursive=False))
        return
    v = f * ARROW_M_PER_N
    rec.log(
        _FORCE,
        rr.Arrows3D(
            origins=[np.asarray(ee, dtype=float) - v],
            vectors=[v],
            colors=[[230, 40, 40]],
            radii=[0.004],
            labels=[f"push {float(np.linalg.norm(f)):.0f} N"],
        ),
    )


def log_target(rec: Any, target: np.ndarray) -> None:
    """Log the target (3,) [m] after a jump."""
    import rerun as rr

    rec.log(
        _TARGET,
        rr.Points3D(
            [np.asarray(target, dtype=float)],
            radii=[0.012],
            colors=[[230, 40, 40]],
            labels=["target (moved)"],
        ),
    )


class PerturbationDrawing:
    """The :class:`envs.teaching.hooks.RunHook` callbacks of perturbed episodes, drawing
    them; mixed into :class:`envs.outputs.rerun.hook.RerunHook`, whose ``rec``,
    ``_set_time``, ``_t_offset`` (the episode's start on the run's clock) and ``_ee_last``
    (the last step's end-effector position) they use."""

    rec: Any
    _t_offset: float
    _ee_last: np.ndarray
    _set_time: Callable[[float], None]

    def perturbation(self, episode: int, time: float, force: np.ndarray) -> None:
        """Draw the external force (3,) [N] as an arrow at the end effector while it acts."""
        self._set_time(self._t_offset + float(time))
        log_force(self.rec, self._ee_last, force)

    def target_moved(self, episode: int, time: float, target: np.ndarray) -> None:
        """Draw the target (3,) [m] where it jumped."""
        self._set_time(self._t_offset + float(time))
        log_target(self.rec, target)
