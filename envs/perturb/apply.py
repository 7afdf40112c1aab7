"""What a perturbation does at each control step of an episode, and what it measures.

:class:`EpisodePerturbation` is given to the teaching loop's episode
(``envs.teaching.loop``), which calls :meth:`~EpisodePerturbation.before_step` before
each control step (before the policy is queried) and
:meth:`~EpisodePerturbation.after_step` after it, then
:meth:`~EpisodePerturbation.finish` for the episode's perturbation fields.

- A force (push, lift) is written to ``data.xfrc_applied`` of its body for exactly the
  control steps it lasts, applied at a point (the end-effector site, or the tool's
  contact sphere) with the couple about the body's centre of mass recomputed each
  step, and cleared at the first step after it; MuJoCo holds it over the step's
  physics substeps.
- A target jump moves the tracker's target (:meth:`envs.tasks.env.TaskEnv.move_target`)
  and the original DS's attractor (:class:`envs.perturb.original.MovableOriginal`)
  together, at once.

Measured per perturbation, with the deviation ``d`` = the end effector's distance to the
intent's path (after a jump: to the path moved with the target):

- ``recover_s``: from the perturbation's end to the first step with ``d`` <= the
  tolerance (the task's ``teacher.tolerance``), before the next perturbation starts
  (0 when the arm is within it as the force ends); None if it never comes back;
- ``max_deviation_m``: the largest ``d`` from its start until it recovered (or the
  next perturbation, or the episode's end);
- ``contact`` and ``joint_limit`` while a force acts (an arm joint within 1 mrad of its
  range); with a force sensor (polish-v2): ``contact_broken``, ``recontact_s`` (from
  the first loss of tool contact to the tool touching again) and the force error
  ``|F - F_target|`` over :data:`FORCE_WINDOW_S` after re-contact (mean and max).

The episode's ``cause`` of a failure: ``"push"`` when the arm touched an obstacle or
reached a joint limit while a force acted, else ``"after"`` (the motion after it);
None when the episode succeeded.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from envs.perturb.schedule import Event

__all__ = ["FORCE_WINDOW_S", "JOINT_LIMIT_MARGIN", "EpisodePerturbation", "force_body"]

FORCE_WINDOW_S = 1.0
"""How long after re-contact the force error is averaged [s]."""

JOINT_LIMIT_MARGIN = 1e-3
"""A joint this close to its range's end [rad] counts as at its limit."""

LOSS_WINDOW_S = 0.1
"""A loss of tool contact up to this long after a force ends counts as broken by it [s]."""


def force_body(env: Any, on_surface: bool) -> tuple[int, Callable[[], np.ndarray]]:
    """The body a force acts on and its point of application (a function of the state).

    Args:
        env: the :class:`envs.tasks.env.TaskEnv`.
        on_surface: the body that touches the surface (a lift): the tool's when the
            scene has one (polish-v2), else the end effector's.

    Returns:
        (body id, a function returning the point (3,) [m] in the world frame).
    """
    m, d = env.model, env.data
    tool = env.names.tool_geom
    if on_surface and tool is not None:
        gid = m.geom(tool).id
        return int(m.geom_bodyid[gid]), lambda: d.geom_xpos[gid]
    sid = m.site(env.names.site).id
    return int(m.site_bodyid[sid]), lambda: d.site_xpos[sid]


class _Watch:
    """The bookkeeping of one perturbation."""

    def __init__(self, event: Event, dt: float, until: int) -> None:
        self.event = event
        self.end = event.start_step + event.steps  # first step without the force
        self.t_end = self.end * dt
        self.until = until  # the next perturbation's first step (or never)
        self.applied = False
        self.recover_s: float | None = None
        self.max_dev = 0.0
        self.contact = False
        self.joint_limit = False
        self.touch0: bool | None = None  # the tool touched the surface when it began
        self.lost_at: float | None = None
        self.target: np.ndarray | None = None  # a jump's new target
        self.recontact_at: float | None = None
        self.fe: list[float] = []


class EpisodePerturbation:
    """The perturbations of one episode (see the module docstring).

    Args:
        env: the :class:`envs.tasks.env.TaskEnv` (after its ``reset``).
        events: the episode's perturbations (:meth:`PerturbationPlan.events`).
        kind: ``"force"`` or ``"jump"``.
        tolerance: recovery tolerance [m].
        on_surface: a lift (the force acts on the body touching the surface).
        original: the policy's :class:`MovableOriginal` (a jump moves it).
        on_force: called ``(time [s], force (3,) [N])`` at every step a force acts, and
            with zeros at the step it is cleared (the run hook's ``perturbation``).
        on_target: called ``(time [s], target (3,) [m])`` when the target jumps.
    """

    def __init__(
        self,
        env: Any,
        events: Sequence[Event],
        kind: str,
        tolerance: float,
        *,
        on_surface: bool = False,
        original: Any = None,
        on_force: Callable[[float, np.ndarray], None] | None = None,
        on_target: Callable[[float, np.ndarray], None] | None = None,
    ) -> None:
        self.env = env
        self.kind = kind
        self.tol = float(tolerance)
        self.dt = float(env.controller.config.control_dt)
        starts = [e.start_step for e in events]
        nxt = [*starts[1:], math.inf]
        self.watches = [_Watch(e, self.dt, u) for e, u in zip(events, nxt, strict=True)]
        self.first = starts[0] if starts else math.inf
        self.original = original
        self.on_force = on_force
        self.on_target = on_target
        self.path = env.intent.path
        self.offset = np.zeros(3)
        self.active: _Watch | None = None
        self.law = getattr(env, "law", None)
        self.sensor = self.law is not None and hasattr(self.law, "reading")
        self.body, self.point = force_body(env, on_surface) if kind == "force" else (-1, None)
        m = env.model
        jids = [m.joint(j).id for j in env.names.joints]
        self.qadr = np.array([m.jnt_qposadr[j] for j in jids])
        lim = np.array([bool(m.jnt_limited[j]) for j in jids])
        rng = np.array([m.jnt_range[j] for j in jids])
        self.q_lo = np.where(lim, rng[:, 0] + JOINT_LIMIT_MARGIN, -np.inf)
        self.q_hi = np.where(lim, rng[:, 1] - JOINT_LIMIT_MARGIN, np.inf)
        self.target0 = None
        if kind == "jump":
            self.target0 = np.array(env.tracker.target, dtype=float)

    # ------------------------------------------------------------------ per step
    def before_step(self, i: int) -> None:
        """Before control step ``i`` (from 0): start, hold or clear a force; jump."""
        if i < self.first:
            return
        t = i * self.dt
        for w in self.watches:
            e = w.event
            if i == e.start_step:
                w.applied = True
                if self.sensor:
                    w.touch0 = self.law.reading.n_contacts > 0
                if self.kind == "jump":
                    w.target = self._jump(t, e.vector)
                else:
                    self.active = w
            if self.kind == "force" and e.steps and i == w.end and self.active is w:
                self._clear(t)
        if self.active is not None:
            self._apply(t, self.active.event.vector)

    def after_step(self, i: int, x: np.ndarray, info: Any) -> None:
        """After control step ``i``: the end effector at ``x`` (3,) [m], the env's info."""
        if i < self.first:
            return
        t = (i + 1) * self.dt
        d = self.path.distance(x - self.offset) if self.kind == "jump" else self.path.distance(x)
        reading = self.law.reading if self.sensor else None
        for w in self.watches:
            e = w.event
            if not w.applied or i >= w.until:
                continue
            during = i < w.end
            if during:
                w.contact = w.contact or bool(info.contact)
                if not w.joint_limit:
                    q = self.env.data.qpos[self.qadr]
                    w.joint_limit = bool(np.any(q <= self.q_lo) or np.any(q >= self.q_hi))
            if w.recover_s is None:
                w.max_dev = max(w.max_dev, d)
                if i + 1 >= w.end and d <= self.tol:  # from the force's last step on
                    w.recover_s = (i + 1 - w.end) * self.dt
            if reading is not None and i >= e.start_step:
                self._force_record(w, t, reading)

    def finish(self, success: bool) -> dict[str, Any]:
        """Clear what is left; the episode's perturbation fields (JSON-able)."""
        if self.active is not None:
            self._clear(None)
        if self.original is not None:
            self.original.reset()
        applied = [w for w in self.watches if w.applied]
        recover = [w.recover_s for w in applied]
        out: dict[str, Any] = {
            "time_to_recover_s": None if (not applied or None in recover) else max(recover),
            "max_deviation_m": max((w.max_dev for w in applied), default=None),
            "cause": None if success else self._cause(applied),
        }
        key = "jumps" if self.kind == "jump" else "pushes"
        out[key] = [self._event_dict(w) for w in self.watches]
        if self.sensor and self.kind == "force":
            fe = [v for w in applied for v in w.fe]
            back = [w.recontact_at - w.lost_at for w in applied if w.recontact_at is not None]
            out["contact_broken"] = any(w.lost_at is not None for w in applied)
            out["recontact_s"] = max(back) if back else None
            out["force_error_after_recontact_n"] = float(np.mean(fe)) if fe else None
            out["force_error_after_recontact_max_n"] = float(np.max(fe)) if fe else None
        return out

    def abort(self) -> None:
        """Leave no force and no offset behind (an episode that raised)."""
        if self.active is not None:
            self._clear(None)
        if self.original is not None:
            self.original.reset()

    # ------------------------------------------------------------------ internals
    def _apply(self, t: float, force: np.ndarray) -> None:
        d = self.env.data
        b = self.body
        arm = self.point() - d.xipos[b]  # type: ignore[misc]
        d.xfrc_applied[b, :3] = force
        d.xfrc_applied[b, 3:] = np.cross(arm, force)
        if self.on_force is not None:
            self.on_force(t, force)

    def _clear(self, t: float | None) -> None:
        self.env.data.xfrc_applied[self.body] = 0.0
        self.active = None
        if self.on_force is not None and t is not None:
            self.on_force(t, np.zeros(3))

    def _jump(self, t: float, offset: np.ndarray) -> np.ndarray:
        self.offset = self.offset + offset
        assert self.target0 is not None
        target = self.target0 + self.offset
        self.env.move_target(target)
        if self.original is not None:
            self.original.move(self.offset)
        if self.on_target is not None:
            self.on_target(t, target)
        return target

    def _force_record(self, w: _Watch, t: float, reading: Any) -> None:
        touch = reading.n_contacts > 0
        if not w.touch0:  # not in contact when it began: nothing to break
            return
        if w.lost_at is None:
            if not touch and t <= w.t_end + LOSS_WINDOW_S:  # lost while it acts, or just after
                w.lost_at = t
            return
        if w.recontact_at is None:
            if touch:
                w.recontact_at = t
            else:
                return
        if t - w.recontact_at <= FORCE_WINDOW_S:
            w.fe.append(abs(float(reading.normal) - float(self.law.target)))

    def _cause(self, applied: list[_Watch]) -> str:
        if any(w.contact or w.joint_limit for w in applied):
            return "push"
        return "after"

    def _event_dict(self, w: _Watch) -> dict[str, Any]:
        e = w.event
        v = np.asarray(e.vector, dtype=float)
        size = float(np.linalg.norm(v))
        common = {
            "applied": w.applied,
            "recover_s": w.recover_s,
            "max_deviation_m": w.max_dev if w.applied else None,
        }
        if self.kind == "jump":
            assert self.target0 is not None
            return {
                "time_s": e.start_step * self.dt,
                "offset_m": v.tolist(),
                "distance_m": size,
                "target": None if w.target is None else w.target.tolist(),
                **common,
            }
        out = {
            "onset_s": e.start_step * self.dt,
            "duration_s": e.steps * self.dt,
            "force_N": v.tolist(),
            "magnitude_N": size,
            "impulse_Ns": size * e.steps * self.dt,
            **common,
            "contact": w.contact,
            "joint_limit": w.joint_limit,
        }
        if self.sensor:
            out["contact_broken"] = w.lost_at is not None
            out["recontact_s"] = (
                None if w.recontact_at is None or w.lost_at is None else w.recontact_at - w.lost_at
            )
        return out
