"""The module paths used before the envs layout (``envs.controller``, ``envs.learning``,
...) still import, and give the very objects of their new homes."""

from __future__ import annotations

import importlib

import pytest

MOVED = {
    "envs.arms": "envs.robot.arms",
    "envs.scene": "envs.robot.scene",
    "envs.controller": "envs.robot.controller",
    "envs.teacher": "envs.teaching.teacher",
    "envs.hooks": "envs.teaching.hooks",
    "envs.learning": "envs.teaching.loop",
    "envs.results": "envs.outputs.results",
    "envs.report": "envs.outputs.report",
    "envs.rerun_log": "envs.outputs.rerun",
    "envs.registry": "envs.tasks.registry",
}


@pytest.mark.parametrize(("old", "new"), sorted(MOVED.items()))
def test_old_path_reexports_the_public_names(old, new):
    before = importlib.import_module(old)
    after = importlib.import_module(new)
    assert "deprecated" in (before.__doc__ or "").lower()
    assert list(before.__all__) == list(after.__all__)
    assert after.__all__
    for name in after.__all__:
        assert getattr(before, name) is getattr(after, name), f"{old}.{name}"


def test_names_users_import_keep_working():
    import envs
    from envs.controller import CartesianVelocityController, ControllerConfig
    from envs.learning import run_task
    from envs.robot.controller import CartesianVelocityController as New
    from envs.tasks.base import TaskEnv
    from envs.tasks.env import TaskEnv as NewEnv
    from envs.teaching.loop import run_task as new_run

    assert CartesianVelocityController is New and run_task is new_run and TaskEnv is NewEnv
    assert ControllerConfig().mode == "position"
    # The full list is checked in tests/envs/tasks/test_tasks.py; here only that it stays.
    assert isinstance(envs.ALL, tuple) and "reach-obstacle-v1" in envs.ALL
    assert callable(envs.load)
