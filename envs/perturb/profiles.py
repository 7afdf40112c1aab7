"""Perturbation profiles: what disturbs an evaluation episode, as ranges drawn per episode.

A profile is a frozen dataclass of ranges with a versioned ``name`` (like the tasks):

- :class:`PushProfile` (``push-v1``, every task): an external force on the end
  effector's body (``data.xfrc_applied``, applied at the end-effector site), once or
  twice per episode, of drawn magnitude, duration, direction and onset;
- :class:`TargetJumpProfile` (``target-jump-v1``, the reach tasks): the target (the
  original DS's attractor and the task's success target) jumps a drawn distance in a
  drawn direction at a drawn onset;
- :class:`LiftProfile` (``lift-v1``, the polishing tasks): a force along the surface's
  outward normal on the body that touches the surface (polish-v2's compliant tool; the
  end effector's body where the arm carries none, polish-v1) that breaks contact for a
  moment.

Every onset is a fraction of the duration of the clean evaluation episode from the same
start (so a push lands in the motion whatever the task's episode length). A *scale*
(``--perturb-scale``) multiplies the drawn force (push, lift) or jump distance
(target-jump); durations, directions and onsets are the same at every scale.

Ranges are ``(low, high)`` with ``low <= high``; a bad one raises
:class:`envs.exceptions.ConfigError` naming the field and what is valid.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import math
from dataclasses import dataclass
from typing import Any, ClassVar

from envs.exceptions import ConfigError

__all__ = ["LiftProfile", "Profile", "PushProfile", "TargetJumpProfile"]

Range = tuple[float, float]

MAX_EVENTS = 4
"""Most perturbations one episode may hold (``count``'s upper bound)."""

UNITS = {
    "onset": "of the clean episode",
    "count": "per episode",
    "magnitude_n": "N",
    "duration_s": "s",
    "elevation_deg": "deg",
    "distance_m": "m",
}
"""The unit of each setting, as ``lmds-bench list`` prints it."""


def _check_range(obj: Any, name: str, *, low: float, high: float = math.inf) -> None:
    """Raise ConfigError unless ``obj.<name>`` is a finite (lo, hi), low <= lo <= hi <= high."""
    value = getattr(obj, name)
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be a range [low, high] of two numbers, got {value!r}"
        ) from None
    bound = f"within [{low:g}, {high:g}]" if math.isfinite(high) else f">= {low:g}"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"{name} must be finite, got {list(value)!r}")
    if lo > hi:
        raise ConfigError(f"{name} must have low <= high, got {list(value)!r}")
    if lo < low or hi > high:
        raise ConfigError(f"{name} must be {bound}, got {list(value)!r}")
    object.__setattr__(obj, name, (lo, hi))


def _check_count(obj: Any) -> None:
    value = obj.count
    try:
        lo, hi = value
        ok = all(isinstance(v, int) and not isinstance(v, bool) for v in (lo, hi))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"count must be a range [low, high] of two integers, got {value!r}")
    if not 1 <= lo <= hi <= MAX_EVENTS:
        raise ConfigError(f"count must satisfy 1 <= low <= high <= {MAX_EVENTS}, got {value!r}")
    object.__setattr__(obj, "count", (int(lo), int(hi)))


@dataclass(frozen=True)
class Profile:
    """What every profile has.

    Attributes:
        onset: when each perturbation starts, as a fraction of the clean evaluation
            episode's duration from the same start, in [0, 1).
        count: how many perturbations one episode holds, drawn uniformly in
            [low, high] (integers, at most :data:`MAX_EVENTS`).
    """

    name: ClassVar[str]
    kind: ClassVar[str]  # "force" (push, lift) or "jump"
    tasks: ClassVar[tuple[str, ...]]  # fnmatch patterns of the task names it applies to
    summary: ClassVar[str]

    onset: Range = (0.15, 0.6)
    count: tuple[int, int] = (1, 1)

    def __post_init__(self) -> None:
        _check_range(self, "onset", low=0.0, high=0.999)
        _check_count(self)

    @property
    def family(self) -> str:
        """The name without its version (``push`` for ``push-v1``)."""
        return self.name.rsplit("-v", 1)[0]

    def applies_to(self, task: str) -> bool:
        """Whether the profile applies to the task named ``task``."""
        return any(fnmatch.fnmatchcase(task, p) for p in self.tasks)

    def to_dict(self) -> dict[str, Any]:
        """The settings as JSON-able values (ranges as lists)."""
        return {f.name: list(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def describe(self) -> str:
        """One line: each field's range with its unit."""
        parts = []
        for f in dataclasses.fields(self):
            lo, hi = getattr(self, f.name)
            unit = UNITS.get(f.name, "")
            text = f"{lo:g}" if lo == hi else f"{lo:g}..{hi:g}"
            parts.append(f"{f.name} {text}{' ' + unit if unit else ''}")
        return ", ".join(parts)


@dataclass(frozen=True)
class PushProfile(Profile):
    """``push-v1``: an external force on the end effector's body (every task).

    Attributes (beyond :class:`Profile`):
        magnitude_n: the force's magnitude [N], >= 0 (times the scale).
        duration_s: how long each push lasts [s], > 0 (rounded to whole control steps).
        elevation_deg: the direction's angle above the horizontal [deg], in [-90, 90];
            the azimuth is uniform in [0, 360) and the direction uniform on the
            sphere's band between the two elevations.

    At scale 1 a push is 40-80 N for 0.1-0.3 s (4-24 N s): the arm's servos hold it to
    millimetres. From about 100-130 N (WAM) the joints' torque limits give way and the
    arm is thrown tens of centimetres (docs/perturbations.md), so scales 0.5-4 run
    from mild to well outside the taught region.
    """

    name: ClassVar[str] = "push-v1"
    kind: ClassVar[str] = "force"
    tasks: ClassVar[tuple[str, ...]] = ("*",)
    summary: ClassVar[str] = "a force on the end effector's body, once or twice per episode"

    onset: Range = (0.15, 0.6)
    count: tuple[int, int] = (1, 2)
    magnitude_n: Range = (40.0, 80.0)
    duration_s: Range = (0.1, 0.3)
    elevation_deg: Range = (-30.0, 30.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_range(self, "magnitude_n", low=0.0)
        _check_range(self, "duration_s", low=1e-3, high=10.0)
        _check_range(self, "elevation_deg", low=-90.0, high=90.0)


@dataclass(frozen=True)
class LiftProfile(Profile):
    """``lift-v1``: a push away from the surface that breaks contact (polishing tasks).

    The force is along the surface's outward normal, on the body that touches the
    surface: polish-v2's compliant tool (pressed with 10 N on a 2000 N/m spring: 15-30 N
    for 0.1-0.3 s lift it off for about 0.2 s), else (polish-v1, no tool) the end
    effector's body.

    Attributes (beyond :class:`Profile`):
        magnitude_n: the force's magnitude [N], >= 0 (times the scale).
        duration_s: how long each lift lasts [s], > 0.
    """

    name: ClassVar[str] = "lift-v1"
    kind: ClassVar[str] = "force"
    tasks: ClassVar[tuple[str, ...]] = ("polish-*",)
    summary: ClassVar[str] = "a push off the surface along its normal that breaks contact"

    onset: Range = (0.3, 0.7)
    count: tuple[int, int] = (1, 1)
    magnitude_n: Range = (15.0, 30.0)
    duration_s: Range = (0.1, 0.3)

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_range(self, "magnitude_n", low=0.0)
        _check_range(self, "duration_s", low=1e-3, high=10.0)


@dataclass(frozen=True)
class TargetJumpProfile(Profile):
    """``target-jump-v1``: the target moves during the episode (reach tasks).

    The original DS's attractor and the task's success target jump together; what the
    learner's modulation (learned about the old target) does then is what is measured.
    A jump is drawn again (same generator) until the new target, at every scale of the
    run, is inside the arm's tracking box and 5 cm clear of every obstacle.

    Attributes (beyond :class:`Profile`):
        distance_m: how far the target jumps [m], >= 0 (times the scale).
        elevation_deg: the jump's angle above the horizontal [deg], in [-90, 90].
    """

    name: ClassVar[str] = "target-jump-v1"
    kind: ClassVar[str] = "jump"
    tasks: ClassVar[tuple[str, ...]] = ("reach-*",)
    summary: ClassVar[str] = "the target (the original DS's attractor) jumps a few cm"

    onset: Range = (0.1, 0.5)
    count: tuple[int, int] = (1, 1)
    distance_m: Range = (0.02, 0.05)
    elevation_deg: Range = (-20.0, 20.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_range(self, "distance_m", low=0.0, high=1.0)
        _check_range(self, "elevation_deg", low=-90.0, high=90.0)
