"""Observation hooks of a task run (used by the rerun logger; a run works without one).

The task runner calls a :class:`RunHook`'s methods in this order::

    run_start
    for each episode (teacher-corrected training episodes, then evaluation episodes,
                      then with a perturbation profile the perturbed evaluation
                      episodes, phase "perturbed", one set per scale):
        episode_start
        perturbation    (perturbed episodes: before each control step a force acts,
                         and once with zeros at the step it is cleared)
        target_moved    (perturbed episodes: when the target jumps)
        step            (every control step; a hook decides itself what to keep)
        learning_update (after each GP-MDS update; online learning may call it mid-episode)
        episode_end
    run_end

All arrays are in the world frame, SI units (m, m/s, rad, s, N). The loop calls
``perturbation`` and ``target_moved`` only when the hook has them (a hook written before
they existed keeps working).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np

if TYPE_CHECKING:
    import mujoco

    from lmds.gpmds import GPMDS

__all__ = ["NullHook", "RunHook", "StepRecord", "modulation", "offers_modulation"]


def offers_modulation(model: Any) -> bool:
    """True if ``model`` offers what GP-MDS offers for drawing its field: ``X`` (N, 3),
    ``targets`` (N, p + 1), ``locality_radius`` and ``parameters_batch`` returning
    (theta, kappa). A learner without them (``gmr``, ``additive-gp``, ``none``) is
    recorded with what it has (speeds, points kept), the rest skipped."""
    try:
        x0 = np.atleast_2d(np.asarray(model.attractor, dtype=float))
        _theta, kappa = model.parameters_batch(x0)
        np.asarray(model.targets)
        np.asarray(model.X)
        float(model.locality_radius)
    except (AttributeError, TypeError, ValueError, NotImplementedError):
        return False
    return len(np.ravel(kappa)) == 1


def modulation(policy: Any) -> Any:
    """A function x (3,) -> (kappa, |theta| [rad]) for the step records, or None when the
    learner's ``parameters`` (if any) is not GP-MDS's ``(theta, kappa)``."""
    from lmds.gpmds import ModulationParameters

    get = getattr(policy, "parameters", None)
    if get is None:
        return None
    try:
        probe = get(np.asarray(policy.attractor, dtype=float))
    except (AttributeError, TypeError, ValueError, NotImplementedError):
        return None
    if not isinstance(probe, ModulationParameters):
        return None

    def at(x: np.ndarray) -> tuple[float, float]:
        theta, kappa = get(x)
        return float(kappa), float(np.linalg.norm(theta))

    return at


class StepRecord(NamedTuple):
    """What happened in one control step.

    Attributes:
        episode: episode index, from 0.
        phase: "train" (teacher may correct) or "eval" (no teacher).
        time: simulation time within the episode [s].
        ee_position: end-effector position, shape (3,) [m].
        ee_velocity: achieved end-effector velocity, shape (3,) [m/s].
        commanded_velocity: velocity sent to the controller, shape (3,) [m/s].
        lmds_velocity: the velocity LMDS asked for at this state, shape (3,) [m/s].
        tracking_error: |achieved - commanded| / max(|commanded|, eps), dimensionless.
        teacher_active: True when the teacher drove this step.
        kappa: GP-MDS speed factor at ee_position.
        rotation_angle: GP-MDS rotation angle |theta| at ee_position [rad].
        success: the task's success flag so far in the episode.
        contact: True when the arm touches an obstacle in this step.
    """

    episode: int
    phase: str
    time: float
    ee_position: np.ndarray
    ee_velocity: np.ndarray
    commanded_velocity: np.ndarray
    lmds_velocity: np.ndarray
    tracking_error: float
    teacher_active: bool
    kappa: float
    rotation_angle: float
    success: bool
    contact: bool


class RunHook(Protocol):
    """Receives what a task run does; every method may be a no-op."""

    def run_start(
        self, task: str, arm: str, model: mujoco.MjModel, data: mujoco.MjData, info: dict[str, Any]
    ) -> None:
        """Once, after the scene is built. ``info`` holds the resolved config and the
        task geometry (targets, obstacles, surface, pattern) as JSON-able values."""

    def episode_start(self, episode: int, phase: str, data: mujoco.MjData) -> None:
        """At the start of each episode, after the reset."""

    def step(self, record: StepRecord, data: mujoco.MjData) -> None:
        """After every control step; ``data`` holds the new state."""

    def learning_update(
        self, episode: int, model: GPMDS, region: tuple[np.ndarray, np.ndarray]
    ) -> None:
        """After GP-MDS has taken corrections; ``region`` is the task box (lo (3,), hi (3,))
        [m] in which the field is worth drawing."""

    def perturbation(self, episode: int, time: float, force: np.ndarray) -> None:
        """Before each control step of a perturbed episode in which an external force
        acts: episode time [s] at the step's start and the force (3,) [N] on the end
        effector's body (a lift: on the body touching the surface); once with zeros at the
        first step without it. A recording draws it as an arrow at the end effector for
        as long as it is non-zero."""

    def target_moved(self, episode: int, time: float, target: np.ndarray) -> None:
        """When the target of a perturbed episode jumps: episode time [s] and the new
        target (3,) [m] (the original DS's attractor and the success target)."""

    def episode_end(self, episode: int, phase: str, summary: dict[str, Any]) -> None:
        """At the end of each episode with its JSON-able summary (success, corrections, ...)."""

    def run_end(self, result: dict[str, Any]) -> None:
        """Once, with the run's result document (the JSON the CLI writes)."""


class NullHook:
    """A hook that ignores everything."""

    def run_start(self, *args: Any, **kwargs: Any) -> None:
        pass

    def episode_start(self, *args: Any, **kwargs: Any) -> None:
        pass

    def step(self, *args: Any, **kwargs: Any) -> None:
        pass

    def learning_update(self, *args: Any, **kwargs: Any) -> None:
        pass

    def perturbation(self, *args: Any, **kwargs: Any) -> None:
        pass

    def target_moved(self, *args: Any, **kwargs: Any) -> None:
        pass

    def episode_end(self, *args: Any, **kwargs: Any) -> None:
        pass

    def run_end(self, *args: Any, **kwargs: Any) -> None:
        pass
