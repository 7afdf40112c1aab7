"""A perturbed run end to end: the robustness curve in the result, seeded, the clean part
untouched, and bad input refused before anything runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envs.cli import main
from envs.teaching.hooks import NullHook
from envs.teaching.loop import run_task

FAST = ["--episodes", "1", "--set", "eval_starts=[[0.5, 0.1, 0.26]]"]
EVAL = {"eval_starts": [[0.5, 0.1, 0.26]]}
PERTURB = ["--perturb", "push", "--perturb-scale", "0.5,2"]


class _Pushes(NullHook):
    def __init__(self) -> None:
        self.forces: list[tuple[int, float, list[float]]] = []
        self.phases: list[str] = []

    def episode_start(self, episode, phase, data):
        self.phases.append(phase)

    def perturbation(self, episode, time, force):
        self.forces.append((episode, time, list(force)))


def _without(doc, *keys):
    return {k: v for k, v in doc.items() if k not in keys}


def test_the_curve_is_seeded_and_leaves_the_clean_run_as_it_is(tmp_path, capsys):
    # the original DS alone (teacher none): it meets the wall after about 0.5 s, a short run
    argv = ["run", "reach-obstacle-v1", "--seed", "3", "--teacher", "none", *FAST]
    assert main([*argv, *PERTURB, "--json", str(tmp_path / "p.json")]) == 0
    out = capsys.readouterr().out
    assert "perturbed push-v1 x0.5:" in out and "perturbed push-v1 x2:" in out
    assert main([*argv, "--json", str(tmp_path / "clean.json")]) == 0
    pert = json.loads((tmp_path / "p.json").read_text())
    clean = json.loads((tmp_path / "clean.json").read_text())

    # the clean part (training and the clean evaluation) is the same to the bit
    assert _without(pert, "timings", "perturbation", "perturbed") == _without(
        clean, "timings", "perturbation", "perturbed"
    )
    assert clean["perturbation"] is None and clean["perturbed"] == []

    # what ran, and one curve point per scale
    p = pert["perturbation"]
    assert p["profile"] == "push-v1" and p["scales"] == [0.5, 2.0]
    assert p["settings"]["magnitude_n"] == [40.0, 80.0] and p["tolerance_m"] == 0.015
    mild, hard = pert["perturbed"]
    for point, scale in ((mild, 0.5), (hard, 2.0)):
        assert point["scale"] == scale
        assert set(point) >= {
            "impulse_Ns",
            "force_N",
            "success_rate",
            "recovered_rate",
            "time_to_recover_s_mean",
            "max_deviation_m_max",
            "failures_push",
            "failures_after",
            "episodes",
        }
        (ep,) = point["episodes"]
        assert ep["phase"] == "perturbed" and ep["scale"] == scale
        assert set(ep) >= {"success", "failure", "time_to_recover_s", "max_deviation_m", "cause"}
        assert ep["cause"] in (None, "push", "after")
        assert ep["cause"] is None if ep["success"] else ep["cause"] is not None
        assert ep["start"] == clean["evaluation"][0]["start"]
        for push in ep["pushes"]:
            assert push["applied"]
            assert push["impulse_Ns"] == pytest.approx(push["magnitude_N"] * push["duration_s"])
    # the same pushes at both scales, four times the force
    for a, b in zip(mild["episodes"][0]["pushes"], hard["episodes"][0]["pushes"], strict=True):
        assert (a["onset_s"], a["duration_s"]) == (b["onset_s"], b["duration_s"])
        np.testing.assert_allclose(b["force_N"], 4 * np.asarray(a["force_N"]))
    assert hard["impulse_Ns"] == pytest.approx(4 * mild["impulse_Ns"])
    assert hard["max_deviation_m_max"] >= mild["max_deviation_m_max"]

    # the same seed gives the same pushes and the same curve (a hook sees them)
    hook = _Pushes()
    again = run_task(
        "reach-obstacle-v1",
        "wam",
        3,
        "none",
        EVAL,
        episodes=1,
        hook=hook,
        perturb="push-v1",
        perturb_scales=[0.5, 2],
    ).to_dict()
    again = json.loads(json.dumps(again))
    assert _without(again, "timings") == _without(pert, "timings")
    assert hook.phases.count("perturbed") == 2
    pushes = [p for point in pert["perturbed"] for p in point["episodes"][0]["pushes"]]
    forced = [f for f in hook.forces if any(f[2])]
    steps = round(sum(p["duration_s"] for p in pushes) / 0.002)
    assert len(forced) == steps  # the hook saw every step a force acted
    assert sum(not any(f[2]) for f in hook.forces) == len(pushes)  # and each clearing


def test_a_target_jump_run_learns_and_evaluates_clean_exactly_as_without_it():
    # the learner is built on a MovableOriginal for a jump: clean, it is the original itself
    runs = [
        run_task("reach-obstacle-v1", "wam", 1, "perfect", EVAL, episodes=1, **kw).to_dict()
        for kw in ({}, {"perturb": "target-jump", "perturb_scales": "1,2"})
    ]
    clean, jumped = (_without(r, "timings", "perturbation", "perturbed") for r in runs)
    assert clean == jumped and clean["points_kept"] > 0  # the teacher corrected it
    one, two = runs[1]["perturbed"]
    assert two["jump_m"] == pytest.approx(2 * one["jump_m"])
    (a,), (b,) = one["episodes"][0]["jumps"], two["episodes"][0]["jumps"]
    np.testing.assert_allclose(b["offset_m"], 2 * np.asarray(a["offset_m"]))
    assert a["time_s"] == b["time_s"] > 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "polish-v1", "--perturb", "shove"], "unknown perturbation profile 'shove'"),
        (["run", "polish-v1", "--perturb", "target-jump"], "does not apply to polish-v1"),
        (["run", "reach-obstacle-v1", "--perturb", "lift"], "does not apply to reach-obstacle"),
        (["run", "reach-obstacle-v1", "--perturb", "push", "--perturb-scale", "0"], "> 0"),
        (["run", "reach-obstacle-v1", "--perturb", "push", "--perturb-scale=-1,2"], "> 0"),
        (
            [
                "run",
                "reach-obstacle-v1",
                "--perturb",
                "push",
                "--perturb-set",
                "magnitude_n=[-5,9]",
            ],
            "magnitude_n must be >= 0",
        ),
        (
            [
                "run",
                "reach-obstacle-v1",
                "--perturb",
                "push",
                "--perturb-set",
                "duration_s=[1,0.5]",
            ],
            "low <= high",
        ),
        (["run", "reach-obstacle-v1", "--perturb-scale", "2"], "need --perturb"),
        (
            ["run", "reach-obstacle-v1", "--perturb", "target-jump", "--perturb-scale", "1,40"],
            "no jump of",
        ),
        (["suite", "--perturb", "lift"], "does not apply to lasa-arm-v1"),
        (["suite", "--perturb", "push", "--perturb-set", "onset=[0.5,2]"], "onset must be"),
    ],
)
def test_bad_perturbations_fail_before_running_and_write_nothing(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--json", str(tmp_path / "out.json")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"lmds-bench {argv[0]}: error: ")
    assert message in err[0]
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_job_with_a_profile_runs_it():
    from envs.sweep.job import execute
    from envs.sweep.spec import plan, spec_from_dict

    doc = {
        "tasks": ["reach-obstacle-v1"],
        "arms": ["wam"],
        "teachers": ["none"],
        "seeds": [0],
        "overrides": {**EVAL, "max_episodes": 1},
        "perturb": "push",
        "perturb_scale": "2",
    }
    (job,) = plan(spec_from_dict(doc))
    result = execute(job.to_dict())
    assert result["perturbation"]["profile"] == "push-v1"
    assert [p["scale"] for p in result["perturbed"]] == [2.0]
    assert result["perturbation"]["settings"] == job.perturb_settings


def test_sweep_takes_the_perturbation_options(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text('tasks = ["reach-obstacle-v1"]\narms = ["wam"]\nseeds = "0"\n')
    out = tmp_path / "store"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(spec), "--perturb", "lift", "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not apply to reach-obstacle-v1" in err[0]
    assert not out.exists()
