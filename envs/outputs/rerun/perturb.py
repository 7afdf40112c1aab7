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

from typing import Any

import numpy as np

__all__ = ["ARROW_M_PER_N", "log_force", "log_target"]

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
