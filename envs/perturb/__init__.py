"""Perturbation profiles and robustness curves (docs/perturbations.md).

Between ``envs.tasks`` and ``envs.teaching``: the profiles (:mod:`.profiles`) and their
registry (:mod:`.registry`), the run's draws (:mod:`.schedule`), what happens per control
step (:mod:`.apply`), the moved original DS of a target jump (:mod:`.original`) and the
curve's points (:mod:`.curve`). The teaching loop runs the perturbed evaluation
(``run_task(perturb=...)``).
"""

from __future__ import annotations

from envs.perturb.profiles import LiftProfile, Profile, PushProfile, TargetJumpProfile
from envs.perturb.registry import PROFILES, get, make_profile, names, parse_scales
from envs.perturb.schedule import PERTURB_STREAM, PerturbationPlan, plan_perturbation

__all__ = [
    "PERTURB_STREAM",
    "PROFILES",
    "LiftProfile",
    "PerturbationPlan",
    "Profile",
    "PushProfile",
    "TargetJumpProfile",
    "get",
    "make_profile",
    "names",
    "parse_scales",
    "plan_perturbation",
]
