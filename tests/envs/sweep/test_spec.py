"""Sweep specs: seed lists, TOML/JSON files, the plan with its resolved configs."""

from __future__ import annotations

import json

import pytest

from envs.exceptions import ConfigError, UnknownNameError
from envs.sweep.spec import SweepSpec, load_spec, parse_seeds, plan, suite_spec


@pytest.mark.parametrize(
    ("text", "seeds"),
    [
        ("0-9,100,200-205", [*range(10), 100, *range(200, 206)]),
        ("3", [3]),
        (" 2 - 4 , 1", [1, 2, 3, 4]),
        ("5,5,4-5", [4, 5]),
        ([7, "1-2"], [1, 2, 7]),
        (0, [0]),
    ],
)
def test_seed_lists(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "bad seed"),
        ("3-1", "ends before it starts"),
        ("-1", "bad seed"),
        ("a", "bad seed"),
        ("1,,2", "bad seed"),
        ("1.5", "bad seed"),
        (True, "seeds must be"),
        ([-2], "must be >= 0"),
        ("0-99999999", "more than"),
    ],
)
def test_bad_seed_lists_say_what_is_valid(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_seeds(text)


SPEC_TOML = """
name = "walls"
tasks = ["reach-obstacle-v1"]
arms = ["wam"]
teachers = ["perfect", "none"]
seeds = "0-1,5"
[overrides]
max_episodes = 2
[grid]
obstacle_top = [0.27, 0.29]
"""


def test_toml_and_json_specs_give_the_same_plan(tmp_path):
    toml_path = tmp_path / "walls.toml"
    toml_path.write_text(SPEC_TOML)
    doc = {
        "name": "walls",
        "tasks": ["reach-obstacle-v1"],
        "arms": ["wam"],
        "teachers": ["perfect", "none"],
        "seeds": [0, 1, 5],
        "overrides": {"max_episodes": 2},
        "grid": {"obstacle_top": [0.27, 0.29]},
    }
    json_path = tmp_path / "walls.json"
    json_path.write_text(json.dumps(doc))
    a, b = load_spec(toml_path), load_spec(json_path)
    assert a == b
    assert a.seeds == (0, 1, 5) and a.grid == {"obstacle_top": [0.27, 0.29]}
    jobs = plan(a)
    assert len(jobs) == 2 * 2 * 3  # grid x teachers x seeds
    heights = sorted({j.config["obstacle_top"] for j in jobs})
    assert heights == [0.27, 0.29]
    assert all(j.config["max_episodes"] == 2 for j in jobs)
    # the resolved config holds every field, not only the overrides
    assert "time_limit" in jobs[0].config and "time_limit" not in jobs[0].overrides


def test_a_grid_key_a_task_lacks_does_not_duplicate_its_runs():
    spec = SweepSpec(
        tasks=("reach-obstacle-v1", "polish-v1"),
        arms=("kuka",),
        teachers=("none",),
        seeds=(0,),
        grid={"obstacle_top": [0.27, 0.29]},
    )
    jobs = plan(spec)
    assert sorted(j.task for j in jobs) == ["polish-v1", "reach-obstacle-v1", "reach-obstacle-v1"]


def test_the_builtin_suite_is_every_task_on_both_arms():
    from envs.tasks.registry import all_names

    jobs = plan(suite_spec())
    assert len(jobs) == len(all_names()) * 2 * 2 * 3
    assert {(j.arm, j.teacher) for j in jobs} == {
        (a, t) for a in ("wam", "kuka") for t in ("perfect", "none")
    }


@pytest.mark.parametrize(
    ("doc", "error", "message"),
    [
        ({"colour": 1}, ConfigError, "unknown spec key"),
        ({"tasks": []}, ConfigError, "non-empty list"),
        ({"grid": {"obstacle_top": []}}, ConfigError, "non-empty list"),
        ({"grid": {"nope": [1]}}, ConfigError, "unknown config key"),
        ({"overrides": {"nope": 1}}, ConfigError, "unknown config key"),
        ({"overrides": {"max_episodes": 0}}, ConfigError, "max_episodes"),
        ({"teachers": ["lazy"]}, ConfigError, "unknown teacher"),
        ({"tasks": ["fly-v1"]}, UnknownNameError, "fly-v1"),
        ({"arms": ["ur5"]}, UnknownNameError, "ur5"),
        ({"seeds": "x"}, ConfigError, "bad seed"),
    ],
)
def test_bad_specs_are_typed_errors(tmp_path, doc, error, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(error, match=message):
        plan(load_spec(path))


def test_unreadable_spec_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_spec(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("tasks = [")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_spec(bad)
    other = tmp_path / "spec.yaml"
    other.write_text("tasks: []")
    with pytest.raises(ConfigError, match=r"\.toml or \.json"):
        load_spec(other)


def test_a_spec_with_learners_plans_a_run_of_each_with_its_settings(tmp_path):
    from envs.sweep.store import run_key
    from lmds.exceptions import UnknownLearnerError

    path = tmp_path / "s.toml"
    path.write_text(
        'tasks = ["reach-obstacle-v1"]\narms = ["wam"]\nteachers = ["perfect"]\nseeds = "0"\n'
        'learners = ["gpmds", "additive-gp"]\n'
        "[learner_settings.additive-gp]\nresidual_tol = 0.02\n"
    )
    jobs = plan(load_spec(path))
    assert [(j.learner, j.learner_settings) for j in jobs] == [
        ("gpmds", {}),
        ("additive-gp", {"residual_tol": 0.02}),
    ]
    assert jobs[1].to_dict()["learner"] == "additive-gp"
    assert len({run_key(j) for j in jobs}) == 2
    base = SweepSpec(tasks=("reach-obstacle-v1",), arms=("wam",), teachers=("perfect",))
    with pytest.raises(UnknownLearnerError, match="unknown learner 'nope'"):
        plan(SweepSpec(**{**base.__dict__, "learners": ("nope",)}))
    with pytest.raises(UnknownLearnerError, match="no setting"):
        plan(
            SweepSpec(
                **{
                    **base.__dict__,
                    "learners": ("gmr",),
                    "learner_settings": {"gmr": {"angle_tol": 1.0}},
                }
            )
        )
    with pytest.raises(ConfigError, match="'learners' does not list"):
        plan(SweepSpec(**{**base.__dict__, "learner_settings": {"gmr": {}}}))
