"""run_task with every built-in learner: the policy is the named learner, recorded in the
result; the default is the task's GP-MDS; recordings skip what a learner does not offer."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envs.teaching.hooks import NullHook
from envs.teaching.loop import run_task
from lmds import GPMDS
from lmds.exceptions import UnknownLearnerError
from lmds.learners import AdditiveGP, DenseGPMDS, GMRLearner, NoLearning

SHORT = {"max_episodes": 1, "eval_starts": [[0.5, 0.1, 0.26]]}
KINDS = {
    "gpmds": GPMDS,
    "gpmds-dense": DenseGPMDS,
    "additive-gp": AdditiveGP,
    "gmr": GMRLearner,
    "none": NoLearning,
}


class _Policies(NullHook):
    """Keeps the policy of every learning update and the step records' kappa."""

    def __init__(self) -> None:
        self.policies: list = []
        self.kappas: list[float] = []

    def learning_update(self, episode, model, region):
        self.policies.append(model)

    def step(self, record, data):
        self.kappas.append(record.kappa)


@pytest.mark.parametrize("learner", list(KINDS))
def test_each_learner_drives_the_run_and_is_recorded(learner):
    hook = _Policies()
    r = run_task(
        "reach-obstacle-v1", "wam", 0, "perfect", dict(SHORT), hook=hook, learner=learner
    ).to_dict()
    assert r["learner"] == learner
    settings = r["learner_settings"]
    json.dumps(settings, allow_nan=False)  # JSON-able
    assert r["episodes"][0]["interventions"] > 0  # the teacher corrected the first episode
    if learner in ("gpmds", "gpmds-dense", "additive-gp"):  # the task's kernel geometry
        assert settings["lengthscale"] == r["config"]["gpmds"]["lengthscale"] == 0.04
        gp = r["config"]["gpmds"]
        assert settings["min_attractor_distance"] == gp["min_attractor_distance"]
    if learner == "additive-gp":  # velocity-unit settings: its own defaults
        assert settings["noise_var"] == 0.1 and settings["residual_tol"] == 0.05
    if learner == "gpmds":
        assert settings["angle_tol"] == r["config"]["gpmds"]["angle_tol"]
    if learner == "gpmds-dense":  # the task's GP-MDS settings are its defaults, minus selection
        assert settings["lengthscale"] == r["config"]["gpmds"]["lengthscale"]
        assert "angle_tol" not in settings
    assert hook.policies, "no learning update"
    assert isinstance(hook.policies[0], KINDS[learner])
    if learner == "none":
        assert r["points_kept"] == 0
    else:
        assert r["points_kept"] > 0
    assert r["timings"]["queries"] > 0 and r["timings"]["query_s"] > 0
    kappa = np.array(hook.kappas)
    if learner in ("gpmds", "gpmds-dense"):
        assert np.isfinite(kappa).all()
    else:  # no GP-MDS modulation to log: recorded as NaN, the run goes on
        assert np.isnan(kappa).all()


def test_learner_settings_override_the_task_defaults_and_bad_ones_fail_first():
    r = run_task(
        "reach-obstacle-v1",
        "wam",
        0,
        "perfect",
        dict(SHORT),
        learner="gpmds",
        learner_settings={"lengthscale": 0.05},
    ).to_dict()
    assert r["learner_settings"]["lengthscale"] == 0.05
    assert r["config"]["gpmds"]["lengthscale"] != 0.05
    with pytest.raises(UnknownLearnerError, match="valid: gpmds"):
        run_task("reach-obstacle-v1", "wam", 0, "perfect", dict(SHORT), learner="nope").to_dict()
    with pytest.raises(UnknownLearnerError, match="no setting"):
        run_task(
            "reach-obstacle-v1",
            "wam",
            0,
            "perfect",
            dict(SHORT),
            learner="gmr",
            learner_settings={"angle_tol": 0.1},
        ).to_dict()


def test_lasa_arm_learner_is_the_planar_model():
    hook = _Policies()
    overrides = {"n_protocol_starts": 0, "max_episodes": 1}
    r = run_task(
        "lasa-arm-v1", "kuka", 0, "none", overrides, hook=hook, learner="additive-gp"
    ).to_dict()
    assert r["learner"] == "additive-gp"
    assert r["learner_settings"]["lengthscale"] == r["config"]["gpmds"]["lengthscale"]
    planar = hook.policies[0]
    assert isinstance(planar.model, AdditiveGP) and planar.model.dim == 2
    assert r["points_kept"] == planar.n_points > 0  # learned from the demos before any episode
    assert np.isnan(hook.kappas).all()


def test_a_recording_of_a_learner_without_parameters_is_written(tmp_path):
    from envs.outputs.rerun import RerunHook

    path = tmp_path / "gmr.rrd"
    r = run_task(
        "reach-obstacle-v1",
        "wam",
        0,
        "perfect",
        dict(SHORT),
        hook=RerunHook(str(path)),
        learner="gmr",
    ).to_dict()
    assert r["learner"] == "gmr" and r["points_kept"] > 0
    assert path.stat().st_size > 10_000
