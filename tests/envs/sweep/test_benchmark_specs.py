"""The measurements' specs in benchmarks/ plan what their headers say (robustness-push.toml:
tests/envs/perturb/test_measurement_spec.py): all-learners.toml and all-learners-noisy.toml,
the ranking of docs/leaderboard.md (every learner of the registry, both arms, seeds 0-9;
the perfect teacher on every single-session task, the noisy one on the v2 tasks), and
sessions.toml, docs/sessions.md's (every session task and variant)."""

from __future__ import annotations

from pathlib import Path

from envs.sweep.spec import load_spec, plan
from envs.tasks.registry import all_names, make_task
from lmds.learners import names

BENCHMARKS = Path(__file__).resolve().parents[3] / "benchmarks"


def _single_session_tasks() -> set[str]:
    return {n for n in all_names() if getattr(make_task(n), "n_sessions", 1) == 1}


def test_the_perfect_teacher_spec_covers_every_single_session_task_and_learner():
    jobs = plan(load_spec(BENCHMARKS / "all-learners.toml"))
    tasks = _single_session_tasks()
    assert {j.task for j in jobs} == tasks
    assert {(j.arm, j.teacher) for j in jobs} == {("wam", "perfect"), ("kuka", "perfect")}
    assert {j.learner for j in jobs} == set(names())
    assert {j.seed for j in jobs} == set(range(10))
    assert len(jobs) == len(tasks) * 2 * len(names()) * 10
    assert all(j.perturb is None for j in jobs)


def test_the_noisy_teacher_spec_covers_the_v2_tasks_and_every_learner():
    jobs = plan(load_spec(BENCHMARKS / "all-learners-noisy.toml"))
    v2 = {t for t in _single_session_tasks() if t.endswith("-v2")}
    assert {j.task for j in jobs} == v2
    assert {j.teacher for j in jobs} == {"noisy"}
    assert {j.learner for j in jobs} == set(names())
    assert len(jobs) == len(v2) * 2 * len(names()) * 10


def test_the_sessions_spec_covers_every_session_task_variant_and_learner():
    from envs.tasks.reach_sessions_v1 import VARIANTS

    jobs = plan(load_spec(BENCHMARKS / "sessions.toml"))
    sessions = {n for n in all_names() if getattr(make_task(n), "n_sessions", 1) > 1}
    assert {j.task for j in jobs} == sessions == {"reach-sessions-v1", "polish-sessions-v1"}
    variants = {(j.task, j.config.get("variant")) for j in jobs}
    assert variants == {("reach-sessions-v1", v) for v in VARIANTS} | {("polish-sessions-v1", None)}
    assert {(j.arm, j.teacher) for j in jobs} == {("wam", "perfect"), ("kuka", "perfect")}
    assert {j.learner for j in jobs} == set(names())
    assert {j.seed for j in jobs} == set(range(10))
    assert len(jobs) == (len(VARIANTS) + 1) * 2 * len(names()) * 10
