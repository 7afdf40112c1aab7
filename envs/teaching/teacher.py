"""The scripted teacher: watches an episode and corrects it along the task's intent.

While an episode runs the teacher compares the end effector with the intent (the task's
reference path or pattern, :class:`envs.tasks.base.Intent`). When the deviation from the
path exceeds ``teacher.tolerance`` (once the intent is engaged, after its ``engage_after``
time), or the arm's clearance to an obstacle falls below ``teacher.contact_margin``, it
takes over, as a kinesthetic correction would: it drives the arm back onto the intent and
along it (pure pursuit) for at most ``teacher.correction_time``, within a total
``teacher.budget`` per episode, and records the (x, xdot) pairs it produced (one every
``record_every`` control steps).

Profiles:
    ``perfect``: as above.
    ``noisy``: as ``perfect`` with Gaussian velocity noise (``teacher.noise`` per axis,
        from the run's generator) on every command it gives.
    ``late``: waits for ``teacher.late_factor`` times the tolerance (and a clearance of
        the margin divided by that factor), then corrects only partially: it commands
        ``teacher.late_blend`` of the intent's velocity plus the rest of the policy's.
    ``none``: never intervenes (the original DS or the learned model runs alone).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from envs.exceptions import UnknownNameError

__all__ = ["PROFILES", "Correction", "ScriptedTeacher"]

PROFILES = ("perfect", "noisy", "late", "none")
"""The teacher profiles."""


class Correction(NamedTuple):
    """One recorded correction.

    Attributes:
        X: positions, shape (N, 3), [m].
        Xdot: the velocities the teacher commanded there, shape (N, 3), [m/s].
        start_time: episode time at which it began [s].
        duration: how long the teacher drove [s].
        reason: ``"deviation"`` or ``"contact"``.
    """

    X: np.ndarray
    Xdot: np.ndarray
    start_time: float
    duration: float
    reason: str


class ScriptedTeacher:
    """A scripted teacher with one of :data:`PROFILES`.

    Args:
        profile: the profile name.
        config: the task config (its ``teacher_*`` fields, ``record_every`` and the
            controller's step via ``dt``).
        rng: the run's generator (used by ``noisy``).
        dt: control period [s].

    Raises:
        UnknownNameError: an unknown profile (the message lists the valid ones).
    """

    def __init__(self, profile: str, config: Any, rng: np.random.Generator, dt: float = 0.002):
        if profile not in PROFILES:
            raise UnknownNameError(
                f"unknown teacher profile {profile!r}; available: {', '.join(PROFILES)}"
            )
        self.profile = profile
        self.rng = rng
        self.dt = float(dt)
        c = config
        late = profile == "late"
        t = c.teacher
        self.tolerance = t.tolerance * (t.late_factor if late else 1.0)
        self.margin = t.contact_margin / (t.late_factor if late else 1.0)
        self.blend = t.late_blend if late else 1.0
        self.noise = t.noise if profile == "noisy" else 0.0
        self.correction_time = t.correction_time
        self.budget = t.budget
        self.speed = t.speed
        self.lookahead = t.lookahead
        self.record_every = int(c.record_every)
        self._intent: Any = None
        self.active = False
        self.time_used = 0.0
        self.interventions = 0
        self._finished: list[Correction] = []
        self.episode_corrections: list[Correction] = []
        self._X: list[np.ndarray] = []
        self._V: list[np.ndarray] = []
        self._t_on = 0.0
        self._reason = ""
        self._k = 0

    @property
    def enabled(self) -> bool:
        """False for the ``none`` profile."""
        return self.profile != "none"

    def begin_episode(self, intent: Any) -> None:
        """Reset the per-episode state for a new episode with ``intent``."""
        self._intent = intent
        self.active = False
        self.time_used = 0.0
        self.interventions = 0
        self._finished = []
        self.episode_corrections = []
        self._X, self._V = [], []

    def act(
        self, t: float, x: np.ndarray, v_policy: np.ndarray, clearance: float
    ) -> tuple[np.ndarray, bool]:
        """The command for this step and whether the teacher gives it.

        Args:
            t: episode time [s].
            x: end-effector position, (3,) [m].
            v_policy: the policy's velocity, (3,) [m/s].
            clearance: arm-obstacle distance [m] (inf without obstacles).

        Returns:
            (velocity (3,) [m/s], teacher active).
        """
        if not self.enabled or self._intent is None:
            return v_policy, False
        if self.active:
            over = t - self._t_on >= self.correction_time or self.time_used >= self.budget
            path = self._intent.path
            at_end = not path.closed and float(np.linalg.norm(path.end - x)) < 0.005
            if over or at_end:
                self._release(t)
                return v_policy, False
        else:
            if self.time_used >= self.budget:
                return v_policy, False
            reason = ""
            if clearance < self.margin:
                reason = "contact"
            elif self._intent.engaged(t) and self._intent.path.distance(x) > self.tolerance:
                reason = "deviation"
            if not reason:
                return v_policy, False
            self.active = True
            self.interventions += 1
            self._t_on = t
            self._reason = reason
            self._k = 0
        v = self._intent.path.pursuit_velocity(x, self.speed, self.lookahead)
        if self.blend < 1.0:
            v = self.blend * v + (1.0 - self.blend) * v_policy
        if self.noise > 0.0:
            v = v + self.rng.normal(0.0, self.noise, 3)
        if self._k % self.record_every == 0:
            self._X.append(np.array(x, dtype=float))
            self._V.append(np.array(v, dtype=float))
        self._k += 1
        self.time_used += self.dt
        return v, True

    def end_episode(self, t: float) -> None:
        """Close a correction still running at the end of the episode."""
        if self.active:
            self._release(t)

    def take_finished(self) -> list[Correction]:
        """The corrections finished since the last call (for online learning)."""
        out, self._finished = self._finished, []
        return out

    def _release(self, t: float) -> None:
        self.active = False
        if self._X:
            c = Correction(
                np.array(self._X), np.array(self._V), self._t_on, t - self._t_on, self._reason
            )
            self._finished.append(c)
            self.episode_corrections.append(c)
        self._X, self._V = [], []
