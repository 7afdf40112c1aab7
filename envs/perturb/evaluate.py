"""The perturbed evaluation of a run: every held-out start again, at each scale."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from envs.perturb.apply import EpisodePerturbation
from envs.perturb.curve import curve_line, curve_point
from envs.perturb.original import MovableOriginal
from envs.perturb.schedule import PerturbationPlan

__all__ = ["perturbed_evaluation"]

#: ``run_episode(index, phase, start, perturb)``: the teaching loop's episode, where
#: ``perturb(env)`` builds the episode's :class:`EpisodePerturbation` after the reset.
RunEpisode = Callable[[int, str, np.ndarray, Callable[[Any], EpisodePerturbation]], dict]


def perturbed_evaluation(
    plan: PerturbationPlan,
    env: Any,
    hook: Any,
    run_episode: RunEpisode,
    starts: np.ndarray,
    evaluation: list[dict[str, Any]],
    first_index: int,
    original: MovableOriginal | None = None,
    say: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """The robustness curve: per scale, the evaluation from every start with its perturbations.

    Args:
        plan: the run's :class:`PerturbationPlan`.
        env: the run's :class:`envs.tasks.env.TaskEnv`.
        hook: the run hook; its ``perturbation(episode, time, force)`` and
            ``target_moved(episode, time, target)``, when it has them, are called.
        run_episode: runs one episode (phase ``"perturbed"``) and returns its summary.
        starts: the held-out evaluation starts, (M, 3) [m], as the clean evaluation ran
            them (the perturbed episode is the clean one until its first perturbation).
        evaluation: the clean evaluation's summaries (their durations place the onsets).
        first_index: the episode index of the first perturbed episode.
        original: the policy's movable original (target jumps), or None.
        say: gets one line per scale.

    Returns:
        One :func:`curve_point` per scale, in the plan's order.
    """
    profile = plan.profile
    dt = float(env.controller.config.control_dt)
    on_force = getattr(hook, "perturbation", None)
    on_target = getattr(hook, "target_moved", None)
    points = []
    index = first_index
    for scale in plan.scales:
        episodes = []
        for j, start in enumerate(starts):
            events = plan.events(j, scale, float(evaluation[j]["duration_s"]), dt)

            def make(env: Any, events: Any = events, ep: int = index) -> EpisodePerturbation:
                return EpisodePerturbation(
                    env,
                    events,
                    profile.kind,
                    plan.tolerance,
                    on_surface=profile.family == "lift",
                    original=original,
                    on_force=None if on_force is None else lambda t, f: on_force(ep, t, f),
                    on_target=None if on_target is None else lambda t, x: on_target(ep, t, x),
                )

            s = run_episode(index, "perturbed", start, make)
            s["scale"] = float(scale)
            episodes.append(s)
            index += 1
        point = curve_point(profile.kind, scale, episodes)
        points.append(point)
        if say is not None:
            say(curve_line(profile.name, point))
    return points
