"""A task's policy as a registered learner (:mod:`lmds.learners`), with the task's defaults.

Every task builds its policy through :func:`build_learner`: the learner's own defaults,
updated by the task's GP-MDS settings (:func:`learner_defaults`), updated by the
caller's settings. The default (``gpmds``, no settings) builds exactly the GP-MDS of
``Task.make_policy``.

Which task settings a learner takes:

- ``gpmds``, ``gpmds-dense``: every GP-MDS setting they have (``gpmds-dense`` has no
  selection thresholds).
- ``additive-gp``: the geometric ones, ``lengthscale`` and ``min_attractor_distance``
  [m], so that its kernel has the task's locality (its defaults, 0.15 and 0.05, are
  for the normalised LASA units). Its velocity-unit settings (``signal_var``,
  ``noise_var`` [(m/s)^2], ``residual_tol`` [m/s]) keep their own defaults: GP-MDS's
  noise and signal variances are of angles and speed factors, not velocities.
- ``gmr``, ``none`` and third-party learners: none (their own defaults).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["DEFAULT_LEARNER", "GEOMETRIC", "GPMDS_FAMILY", "build_learner", "learner_defaults"]

#: The learner of every task unless another is named.
DEFAULT_LEARNER = "gpmds"
#: Learners that take a task's GP-MDS settings as their defaults.
GPMDS_FAMILY = ("gpmds", "gpmds-dense")
#: The task settings of the kernel's geometry [m], shared with ``additive-gp``.
GEOMETRIC = ("lengthscale", "min_attractor_distance")


def learner_defaults(name: str, gpmds_settings: Mapping[str, Any]) -> dict[str, Any]:
    """The task's defaults for learner ``name``: its GP-MDS settings that ``name`` has.

    Args:
        name: a registered learner name.
        gpmds_settings: the task's GP-MDS settings (lengthscale [m], noise_var, ...).

    Returns:
        For ``gpmds`` / ``gpmds-dense`` the settings the learner accepts; for
        ``additive-gp`` those of :data:`GEOMETRIC`; else ``{}`` (see the module doc).
    """
    if name == "additive-gp":
        return {k: gpmds_settings[k] for k in GEOMETRIC if k in gpmds_settings}
    if name not in GPMDS_FAMILY:
        return {}
    from lmds.learners import describe

    valid = {s.name for s in describe(name).settings}
    return {k: v for k, v in gpmds_settings.items() if k in valid}


def build_learner(
    name: str,
    original: Any,
    gpmds_settings: Mapping[str, Any],
    settings: Mapping[str, Any] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Build learner ``name`` on ``original`` with the task's defaults.

    Args:
        name: a registered learner name (:func:`lmds.learners.names`).
        original: the original dynamics f (an ``lmds.DynamicalSystem``).
        gpmds_settings: the task's GP-MDS settings (see :func:`learner_defaults`).
        settings: the caller's settings; they override the task's defaults.

    Returns:
        ``(learner, resolved)``: the learner and every setting it was built with
        (the learner's defaults, the task's, the caller's), as JSON-able values.

    Raises:
        UnknownLearnerError: unknown learner or setting (the message lists the valid ones).
        LearnerLoadError: a third-party learner cannot be loaded or built.
        InvalidInputError: a built-in learner rejects a setting's value.
    """
    from lmds.learners import make, resolve_settings

    given = dict(settings or {})
    resolved = resolve_settings(name, **{**learner_defaults(name, gpmds_settings), **given})
    learner = make(name, original, **resolved)
    return learner, resolved
