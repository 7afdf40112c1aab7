"""Perturbations in training episodes (``perturb_train``): the push reaches the arm while
the teacher corrects, the draws are seeded and leave the evaluation's as they are, the
option is recorded and part of the run key, and bad input is refused before anything runs."""

from __future__ import annotations

import numpy as np
import pytest

from envs.cli import main
from envs.perturb import plan_perturbation
from envs.tasks.registry import make_task
from envs.teaching.hooks import NullHook
from envs.teaching.loop import run_task

EVAL = {"eval_starts": [[0.5, 0.1, 0.26]]}


class _Steps(NullHook):
    """Keeps the end effector's position of every training step and the forces seen."""

    def __init__(self) -> None:
        self.x: list[np.ndarray] = []
        self.forces: list[tuple[int, float]] = []

    def step(self, record, data):
        if record.phase == "train" and record.episode == 0:
            self.x.append(np.array(record.ee_position))

    def perturbation(self, episode, time, force):
        if any(force):
            self.forces.append((episode, time))


def _first_training_episode(train_scale):
    hook = _Steps()
    result = run_task(
        "reach-obstacle-v1",
        "wam",
        3,
        "perfect",
        EVAL,
        episodes=1,
        hook=hook,
        perturb="push",
        perturb_scales=[1],
        perturb_train=train_scale,
    ).to_dict()
    return result, np.array(hook.x), hook


def test_a_training_episode_is_pushed_while_the_teacher_corrects():
    pushed, x_pushed, hook = _first_training_episode(2.0)
    clean, x_clean, _ = _first_training_episode(None)
    (ep,) = pushed["episodes"]
    assert pushed["perturbation"]["train_scale"] == 2.0
    assert clean["perturbation"]["train_scale"] is None and "pushes" not in clean["episodes"][0]
    assert ep["pushes"] and all(p["applied"] for p in ep["pushes"])
    first = ep["pushes"][0]
    onset = round(first["onset_s"] / 0.002)
    steps = round(first["duration_s"] / 0.002)
    # the same episode (same seed, same start) until the push, then carried off by it
    np.testing.assert_array_equal(x_pushed[:onset], x_clean[:onset])
    gap = np.linalg.norm(x_pushed[onset : onset + steps] - x_clean[onset : onset + steps], axis=1)
    assert gap.max() > 0.01  # 80-160 N throws the WAM centimetres (its joints give way)
    assert ep["max_deviation_m"] > 0.01
    assert 80 <= first["magnitude_N"] <= 160  # push-v1's 40-80 N at scale 2
    # the hook saw every step of the training pushes (a recording draws them)
    forced = sum(e == 0 for e, _ in hook.forces)
    assert forced == sum(round(p["duration_s"] / 0.002) for p in ep["pushes"])
    # the teacher still corrects a pushed training episode
    assert ep["interventions"] >= 1 and pushed["points_kept"] > 0
    # the evaluation's pushes are drawn the same with and without training perturbations
    # (their onsets are fractions of the clean episode, which the training changed)
    a, b = (r["perturbed"][0]["episodes"][0]["pushes"] for r in (pushed, clean))
    same = ("duration_s", "force_N")
    assert [[p[k] for k in same] for p in a] == [[p[k] for k in same] for p in b]


def test_the_training_draws_are_seeded_and_apart_from_the_evaluation():
    task = make_task("reach-obstacle-v1", "wam", EVAL, 0)

    def plan(seed, train):
        return plan_perturbation("push", None, "1,2", task, seed, train_scale=train)

    one, again, other = plan(5, 1.5), plan(5, 1.5), plan(6, 1.5)
    assert len(one.train_draws) == task.config.max_episodes
    for x, y in zip(one.train_draws, again.train_draws, strict=True):
        for d, e in zip(x, y, strict=True):
            assert (d.onset, d.duration_s, d.size) == (e.onset, e.duration_s, e.size)
            np.testing.assert_array_equal(d.direction, e.direction)
    assert [d.size for ds in one.train_draws for d in ds] != [
        d.size for ds in other.train_draws for d in ds
    ]
    # the evaluation's draws do not change with a training scale
    bare = plan(5, None)
    assert bare.train_draws == () and bare.describe()["train_scale"] is None
    for x, y in zip(one.draws, bare.draws, strict=True):
        assert [d.size for d in x] == [d.size for d in y]
    ev = one.training_events(0, 3.0, 0.002)
    assert ev and ev[0].start_step == round(one.train_draws[0][0].onset * 3.0 / 0.002)
    np.testing.assert_allclose(
        np.linalg.norm(ev[0].vector), 1.5 * one.train_draws[0][0].size, rtol=1e-12
    )


def test_the_training_scale_is_in_the_run_key_and_the_file_name():
    from envs.sweep.spec import plan, spec_from_dict
    from envs.sweep.store import file_name, run_key

    doc = {
        "tasks": ["reach-obstacle-v1"],
        "arms": ["wam"],
        "teachers": ["perfect"],
        "seeds": [0],
        "perturb": "push",
    }
    (bare,) = plan(spec_from_dict(doc))
    (trained,) = plan(spec_from_dict({**doc, "perturb_train": 2}))
    assert bare.perturb_train is None and "perturb_train" not in bare.to_dict()
    assert trained.perturb_train == 2.0 and trained.to_dict()["perturb_train"] == 2.0
    assert run_key(bare) != run_key(trained)
    assert "push-v1-train2" in file_name(trained, run_key(trained))
    assert "train" not in file_name(bare, run_key(bare))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "reach-obstacle-v1", "--perturb-train", "1"], "need --perturb"),
        (
            ["run", "reach-obstacle-v1", "--perturb", "push", "--perturb-train", "0"],
            "> 0",
        ),
        (
            ["run", "reach-obstacle-v1", "--perturb", "push", "--perturb-train", "1,2"],
            "one scale",
        ),
        (
            ["run", "reach-obstacle-v1", "--perturb", "target-jump", "--perturb-train", "1"],
            "cannot perturb training episodes",
        ),
        (["suite", "--perturb", "push", "--perturb-train", "x"], "not a number"),
        (["suite", "--perturb-train", "1"], "need --perturb"),
    ],
)
def test_bad_training_perturbations_fail_before_running(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--json", str(tmp_path / "out.json")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"lmds-bench {argv[0]}: error: ")
    assert message in err[0]
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_spec_with_perturb_train_is_checked(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'tasks = ["reach-obstacle-v1"]\narms = ["wam"]\nseeds = "0"\n'
        'perturb = "target-jump"\nperturb_train = 1\n'
    )
    out = tmp_path / "store"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(spec), "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot perturb training episodes" in err[0]
    assert not out.exists()


def test_the_training_progress_line_counts_the_pushes_applied():
    from envs.teaching.loop import _pushed

    assert _pushed({"pushes": [{"applied": True}, {"applied": False}]}) == ", 1 push(es) applied"
    assert _pushed({"pushes": []}) == ", 0 push(es) applied"
    assert _pushed({"success": True}) == ""  # no --perturb-train: the line as before
