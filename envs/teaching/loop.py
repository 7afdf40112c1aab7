"""The incremental-learning loop: teacher-corrected episodes, then a held-out evaluation.

:func:`run_task` runs one task on one arm with one seed (docs/method.md#the-loop):

1. The policy starts as the learner (GP-MDS by default; any name of
   :func:`lmds.learners.names`) on the task's original DS (for ``lasa-arm-v1``: the
   planar model, already learned from the shape's demonstrations).
2. Training episodes, each from a start drawn with the run's generator: the policy drives
   the arm, the scripted teacher corrects it (:mod:`envs.teaching.teacher`), and the
   corrections go into the learner's ``add_demonstration`` (every learner gets the same
   pairs): ``learning="online"`` when each correction ends (during the episode),
   ``"episode"`` after the episode. The loop stops after the first episode that
   succeeds with no intervention, or with only corrections the learner could not absorb
   (:func:`converged_episode`), or after ``max_episodes``. A task whose config sets
   ``min_episodes = n`` runs at least ``n`` training episodes before such an episode
   can stop it (``lasa-arm-v2``: 10, each training demo shown twice); the others can
   stop from the first.
3. Evaluation without the teacher from the task's deterministic held-out starts.
4. With a perturbation profile (``perturb``, :mod:`envs.perturb`): the evaluation again,
   once per scale, each episode with the profile's perturbations (phase
   ``"perturbed"``), after the clean one; the result's ``perturbed`` holds the curve.
   With ``perturb_train`` the training episodes are perturbed too (step 2).

One ``np.random.Generator`` per run (from the seed, owned by the environment) draws the
training starts and the noisy teacher's noise; the perturbations come from a generator
of their own (``[seed, PERTURB_STREAM]``, :mod:`envs.perturb.schedule`), so a profile
changes nothing of the clean run. The same seed gives the same result apart from the
``timings`` block.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from envs.perturb.apply import EpisodePerturbation
from envs.perturb.evaluate import perturbed_evaluation, training_perturbation
from envs.perturb.original import MovableOriginal, movable_learner
from envs.perturb.schedule import PerturbationPlan, plan_perturbation
from envs.tasks.config import config_to_dict
from envs.tasks.env import TaskEnv
from envs.tasks.registry import make_task
from envs.teaching.effort import EffortCurve
from envs.teaching.hooks import NullHook, RunHook, StepRecord, modulation
from envs.teaching.result import SOLVED_EVALUATION_RATE, RunResult, run_metrics, run_result
from envs.teaching.teacher import ScriptedTeacher
from lmds._parallel import raise_pending_interrupt

__all__ = ["SOLVED_EVALUATION_RATE", "converged_episode", "run_task"]

Progress = Callable[[str], None]


def _json_number(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _clean(d: dict[str, Any]) -> dict[str, Any]:
    return {k: _json_number(v) for k, v in d.items()}


class _Run:
    def __init__(self, env: TaskEnv, policy: Any, teacher: ScriptedTeacher, hook: RunHook):
        self.env = env
        self.policy = policy
        self.teacher = teacher
        self.hook = hook
        self.log_steps = type(hook) is not NullHook  # subclasses may keep steps
        self.online = env.task.config.learning == "online"
        self.learn_s = 0.0
        self.query_s = 0.0
        self.queries = 0
        self.modulation = modulation(policy) if self.log_steps else None
        # wall and simulated time per phase [s] ("train", "eval", "perturbed", ...)
        self.wall: defaultdict[str, float] = defaultdict(float)
        self.sim: defaultdict[str, float] = defaultdict(float)
        self.transit_s = 0.0
        self.region = env.task.region()
        self.unabsorbed = 0  # corrections of the current episode that added no point

    def _learn(self, episode: int, corrections: list[Any]) -> int:
        kept = 0
        for c in corrections:
            t0 = time.perf_counter()
            n = int(self.policy.add_demonstration(c.X, c.Xdot))
            self.learn_s += time.perf_counter() - t0
            kept += n
            self.unabsorbed += n == 0
            self.hook.learning_update(episode, self.policy, self.region)
        return kept

    def episode(
        self,
        index: int,
        phase: str,
        start: np.ndarray,
        perturb: Callable[[TaskEnv], EpisodePerturbation] | None = None,
    ) -> dict[str, Any]:
        """Run one episode; ``perturb`` builds its perturbations after the reset."""
        env, hook = self.env, self.hook
        train = phase == "train"
        env.teacher = self.teacher if train and self.teacher.enabled else None
        t0 = time.perf_counter()
        ts = env.reset(start)
        t1 = time.perf_counter()
        self.transit_s += t1 - t0
        hook.episode_start(index, phase, env.data)
        pert = None if perturb is None else perturb(env)
        try:
            summary = self._steps(index, phase, start, ts, pert, t1)
        except BaseException:
            if pert is not None:
                pert.abort()
            raise
        hook.episode_end(index, phase, summary)
        return summary

    def evaluate(
        self, starts: Sequence[np.ndarray], first: int, phase: str = "eval"
    ) -> list[dict[str, Any]]:
        """Run the policy without the teacher from each start, in order.

        Args:
            starts: the episodes' end-effector starts, each (3,) [m].
            first: the episode index of the first one (the others follow).
            phase: the episodes' phase label (``"eval"``; the hook and the timings
                group episodes by it).

        Returns:
            One episode summary per start, in the starts' order.
        """
        return [self.episode(first + j, phase, start) for j, start in enumerate(starts)]

    def _steps(
        self,
        index: int,
        phase: str,
        start: np.ndarray,
        ts: Any,
        pert: EpisodePerturbation | None,
        t1: float,
    ) -> dict[str, Any]:
        env, policy, hook = self.env, self.policy, self.hook
        vmax = float(env.task.config.max_speed)
        train = phase == "train"
        self.unabsorbed = 0
        kept = 0
        contact = False
        steps = 0
        err_sum = 0.0
        err_max = 0.0
        x = ts.observation["ee_position"]
        velocity = policy.velocity
        advance = env.advance
        learn_online = train and self.online and env.teacher is not None
        log_steps = self.log_steps
        while not env.done:
            raise_pending_interrupt()  # a Ctrl-C whose exception a finalizer swallowed
            if pert is not None:
                pert.before_step(steps)
            q0 = time.perf_counter()
            v = _capped(velocity(x), vmax)
            self.query_s += time.perf_counter() - q0
            self.queries += 1
            advance(v)
            x = env.ee_position_view
            info = env.info
            if pert is not None:
                pert.after_step(steps, x, info)
            steps += 1
            contact = contact or info.contact
            e = info.tracking_error
            err_sum += e
            if e > err_max:
                err_max = e
            if learn_online and not info.teacher_active:
                done = self.teacher.take_finished()
                if done:
                    kept += self._learn(index, done)
            if log_steps:
                at = self.modulation
                kappa, angle = at(x) if at else (math.nan, math.nan)
                hook.step(
                    StepRecord(
                        index,
                        phase,
                        info.time,
                        x,
                        info.achieved_velocity,
                        info.commanded_velocity,
                        info.policy_velocity,
                        info.tracking_error,
                        info.teacher_active,
                        kappa,
                        angle,
                        info.success,
                        info.contact,
                    ),
                    env.data,
                )
        t_end = float(env.data.time)
        corrections: list[Any] = []
        if env.teacher is not None:
            self.teacher.end_episode(t_end)
            corrections = self.teacher.episode_corrections
            kept += self._learn(index, self.teacher.take_finished())
        self.wall[phase] += time.perf_counter() - t1
        self.sim[phase] += t_end
        tracker = env.tracker
        summary = {
            "episode": index,
            "phase": phase,
            "start": np.round(start, 6).tolist(),
            "success": bool(tracker.success),
            "failure": env.failure,
            "duration_s": t_end,
            "steps": steps,
            "contact": contact,
            "interventions": len(corrections),
            "unabsorbed_corrections": self.unabsorbed,
            "correction_time_s": float(sum(c.duration for c in corrections)),
            "correction_pairs": int(sum(len(c.X) for c in corrections)),
            "points_added": kept,
            "points_total": int(policy.n_points),
            "tracking_error_mean": err_sum / max(steps, 1),
            "tracking_error_max": err_max,
            "metrics": _clean(tracker.metrics()),
        }
        if pert is not None:
            summary.update(pert.finish(bool(tracker.success)))
        return summary


def converged_episode(summary: dict[str, Any]) -> bool:
    """Whether a training episode ends the loop: it succeeded and left the model unchanged.

    That is, it had no intervention, or only corrections the learner could not absorb
    (each added no point: they repeat what the model already does, or lie within r0 of
    the attractor, where GP-MDS keeps no data). Such corrections would recur in every
    later episode without changing anything, so they do not hold the loop back; they are
    counted in ``unabsorbed_corrections``.

    Args:
        summary: one training episode's summary (``success``, ``interventions``,
            ``unabsorbed_corrections``).
    """
    return bool(summary["success"]) and (
        summary["interventions"] == summary["unabsorbed_corrections"]
    )


def _capped(v: np.ndarray, vmax: float) -> np.ndarray:
    """The task's speed cap for every learner, keeping the direction (docs/method.md#speed-cap).

    GP-MDS caps its own output at the same ``max_speed``; the margin keeps its already
    capped velocities untouched to the last bit. Learners without a cap (gmr,
    additive-gp) get it here, so all run under the same bound.
    """
    n = math.sqrt(float(v @ v))
    if n > vmax * (1.0 + 1e-9):
        return v * (vmax / n)
    return v


def _pushed(s: dict[str, Any]) -> str:
    """``, 2 push(es) applied`` for a training episode under --perturb-train (pushes and
    lifts: training takes no target jump), else ``""``."""
    if "pushes" not in s:
        return ""
    return f", {sum(bool(e['applied']) for e in s['pushes'])} push(es) applied"


def _outcome(s: dict[str, Any]) -> str:
    if not s["success"]:
        return f"fail ({s['failure']})"
    if s["interventions"] > s["unabsorbed_corrections"]:
        return "success with the teacher's help"
    if s["interventions"]:
        return "success; the corrections added nothing the model could learn"
    return "success on its own"


def run_task(
    name: str,
    arm: str | None = None,
    seed: int = 0,
    teacher: str = "perfect",
    config: Any = None,
    *,
    episodes: int | None = None,
    hook: RunHook | None = None,
    progress: Progress | None = None,
    learner: str = "gpmds",
    learner_settings: dict[str, Any] | None = None,
    perturb: str | None = None,
    perturb_scales: Sequence[float] | str | None = None,
    perturb_settings: dict[str, Any] | None = None,
    perturb_train: float | None = None,
) -> RunResult:
    """Run the incremental loop on one task and return its result.

    Args:
        name: task name (see :data:`envs.ALL`).
        arm: one of ``envs.robot.arms.ARMS`` (the arm registry); None for the task's default arm.
        seed: the run's seed.
        teacher: teacher profile, one of :data:`envs.teaching.teacher.PROFILES`.
        config: None, the task's config instance, or a dict of overrides.
        episodes: overrides the config's ``max_episodes``.
        hook: a :class:`envs.teaching.hooks.RunHook` (e.g. the rerun logger); None: no logging.
        progress: called with one line of text per episode.
        learner: the policy's learner, a name from :func:`lmds.learners.names`, built by
            the task (:meth:`envs.tasks.base.Task.make_learner`) on its original DS;
            ``gpmds`` and ``gpmds-dense`` take the task's GP-MDS settings as defaults.
            For ``lasa-arm-v1`` it is the planar model's learner (normalised units,
            learned from the shape's demos first).
        learner_settings: the learner's settings (override the defaults).
        perturb: a perturbation profile (``push``, ``target-jump``, ``lift``, or a
            versioned name, :mod:`envs.perturb`): after the clean evaluation, the
            evaluation runs again once per scale with the profile's perturbations; None:
            the clean evaluation only.
        perturb_scales: the robustness curve's scales (each multiplies the force or the
            jump distance), a sequence or text like ``"0.5,1,2,4"``; None: ``(1,)``.
        perturb_settings: overrides of the profile's ranges (field -> [low, high]).
        perturb_train: with a force profile, also perturb every training episode at
            this scale (the teacher still corrects); None: training is unperturbed.

    Returns:
        A :class:`envs.teaching.result.RunResult` (``to_dict()``: the JSON document):
        what ran (learner_settings and config resolved; geometry: the task's, for the v2
        tasks the one drawn from the seed), converged (the loop reached an episode that
        succeeded and left the model unchanged, :func:`converged_episode`), solved
        (converged and at least :data:`SOLVED_EVALUATION_RATE` of the held-out evaluation
        succeeded), episodes_to_convergence, unabsorbed_corrections (training corrections
        that added no point), correction_time_s, points_kept, metrics,
        evaluation_success_rate, episodes, evaluation, perturbation and perturbed (the
        robustness curve, :func:`envs.perturb.curve.curve_point` per scale), timings,
        versions.

    Raises:
        UnknownNameError, ConfigError: bad task, arm, teacher, config or perturbation
            (unknown profile, one that does not apply to the task, a bad range or
            scale), before anything runs.
        UnknownLearnerError, LearnerLoadError: unknown learner or setting, or a
            third-party learner that cannot be built (also before anything runs).
    """
    t_start = time.perf_counter()
    if isinstance(config, dict) and episodes is not None:
        config = {**config, "max_episodes": episodes}
    elif episodes is not None:
        config = {"max_episodes": episodes} if config is None else config
        if not isinstance(config, dict):
            import dataclasses

            config = dataclasses.replace(config, max_episodes=episodes)
    task = make_task(name, arm, config, seed)
    plan = None
    if perturb is not None or perturb_train is not None:  # a training scale alone: refused
        plan = plan_perturbation(
            perturb, perturb_settings, perturb_scales, task, seed, perturb_train
        )
    env = TaskEnv(task, seed=seed)
    teach = ScriptedTeacher(teacher, task.config, env.rng, env.controller.config.control_dt)
    original = None
    if plan is not None and plan.profile.kind == "jump":
        policy, resolved, original = movable_learner(task, learner, learner_settings)
    else:
        policy, resolved = task.make_learner(learner, learner_settings)
    hook = NullHook() if hook is None else hook
    say = progress or (lambda _line: None)
    cfg = config_to_dict(task.config)
    info = {
        "config": cfg,
        "geometry": task.geometry(),
        "teacher": teacher,
        "seed": int(seed),
        "region": [a.tolist() for a in task.region()],
        "learner": learner,
        "learner_settings": resolved,
        "perturbation": None if plan is None else plan.describe(),
    }
    hook.run_start(task.name, task.arm, env.model, env.data, info)
    try:
        run = _Run(env, policy, teach, hook)
        if getattr(task, "n_sessions", 1) > 1:  # docs/sessions.md
            from envs.teaching.sessions import run_sessions

            return run_sessions(task, run, teacher, seed, cfg, say, t_start, info)
        return _run_loop(task, run, teacher, seed, cfg, say, t_start, info, plan, original)
    except BaseException:
        abort = getattr(hook, "abort", None)  # e.g. RerunHook: leave no partial recording
        if abort is not None:
            abort()
        raise


def _run_loop(
    task: Any,
    run: _Run,
    teacher: str,
    seed: int,
    cfg: dict[str, Any],
    say: Any,
    t_start: float,
    info: dict[str, Any],
    plan: PerturbationPlan | None,
    original: MovableOriginal | None,
) -> RunResult:
    env, policy, hook = run.env, run.policy, run.hook
    if policy.n_points:  # a policy learned before any episode (lasa-arm): show its field
        hook.learning_update(0, policy, run.region)
    setup_s = time.perf_counter() - t_start

    episodes_out: list[dict[str, Any]] = []
    to_convergence: int | None = None
    c = task.config
    min_episodes = int(getattr(c, "min_episodes", 1))
    curve = EffortCurve(c.effort_curve_starts, c.max_episodes * c.teacher.budget)
    curve.point(run, task.eval_starts())
    for k in range(task.config.max_episodes):
        start = task.training_start(env.rng)
        s = run.episode(k, "train", start, training_perturbation(plan, k, run.hook))
        episodes_out.append(s)
        curve.add_episode(s)
        curve.point(run, task.eval_starts())
        say(
            f"  train {k + 1}/{task.config.max_episodes}: "
            f"{_outcome(s)}, "
            f"{s['interventions']} correction(s) {s['correction_time_s']:.1f} s, "
            f"{s['points_total']} points{_pushed(s)}"
        )
        if k + 1 >= min_episodes and converged_episode(s):
            to_convergence = k + 1
            break

    n_train = len(episodes_out)
    starts = task.eval_starts()
    evaluation = run.evaluate(starts, n_train)
    eval_rate = float(np.mean([e["success"] for e in evaluation]))
    say(f"  eval: {sum(e['success'] for e in evaluation)}/{len(evaluation)} held-out starts")
    perturbed: list[dict[str, Any]] = []
    if plan is not None:
        first = n_train + len(evaluation)
        perturbed = perturbed_evaluation(
            plan, run.env, run.hook, run.episode, starts, evaluation, first, original, say
        )

    metrics = run_metrics(episodes_out, evaluation)
    metrics.update(curve.metrics())

    total = time.perf_counter() - t_start
    timings = {
        "total_s": total,
        "setup_s": setup_s,
        "transit_s": run.transit_s,
        "learning_s": run.learn_s,
        "query_s": run.query_s,
        "queries": run.queries,
        "train_wall_s": run.wall["train"],
        "train_sim_s": run.sim["train"],
        "eval_wall_s": run.wall["eval"],
        "eval_sim_s": run.sim["eval"],
        "real_time_factor_train": run.sim["train"] / max(run.wall["train"], 1e-9),
        "real_time_factor_eval": run.sim["eval"] / max(run.wall["eval"], 1e-9),
    }
    for phase in [p for p, on in (("perturbed", plan), ("curve", curve.active)) if on]:
        timings[f"{phase}_wall_s"], timings[f"{phase}_sim_s"] = run.wall[phase], run.sim[phase]
    result = run_result(
        task, seed, teacher, info, cfg, policy.n_points, episodes_out, evaluation, eval_rate,
        to_convergence, metrics, timings,
        perturbation=None if plan is None else plan.describe(),
        perturbed=perturbed,
        effort_curve=curve.to_dict(),
    )  # fmt: skip
    hook.run_end(result.to_dict())
    return result
