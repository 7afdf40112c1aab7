"""The learner flags of lmds-bench: --learner / --learner-set / --learners, `list`, and a
third-party learner from an entry point, found on sys.path by a fresh process."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from learner_plugin import write_distribution

from envs.cli import main

FAST = ["--episodes", "1", "--set", "eval_starts=[[0.5, 0.1, 0.26]]"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "reach-obstacle-v1", "--learner", "nope"], "unknown learner 'nope'; valid: gpmds"),
        (
            ["run", "reach-obstacle-v1", "--learner", "gmr", "--learner-set", "angle_tol=0.1"],
            "learner 'gmr' has no setting(s) angle_tol; valid: n_components",
        ),
        (["run", "reach-obstacle-v1", "--learner-set", "lengthscale=0.1"], "needs --learner"),
        (["run", "reach-obstacle-v1", "--learner", "gpmds", "--learner-set", "x"], "key=value"),
        (["suite", "--learners", "gpmds,nope", "--seeds", "0"], "unknown learner 'nope'"),
        (["lasa", "--shapes", "Sshape", "--learner", "nope"], "unknown learner 'nope'"),
    ],
)
def test_unknown_learner_or_setting_exits_2_with_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "out.json"
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--json", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_run_records_the_learner_and_its_settings(tmp_path, capsys):
    path = tmp_path / "run.json"
    argv = ["run", "reach-obstacle-v1", "--learner", "additive-gp", *FAST]
    assert main([*argv, "--learner-set", "residual_tol=0.02", "--json", str(path)]) == 0
    doc = json.loads(path.read_text())
    assert doc["learner"] == "additive-gp"
    assert doc["learner_settings"]["residual_tol"] == 0.02
    assert doc["learner_settings"]["lengthscale"] == doc["config"]["gpmds"]["lengthscale"]
    assert "additive-gp" in capsys.readouterr().out  # the summary line names the learner


def test_list_prints_the_learners_with_their_settings(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("gpmds", "gpmds-dense", "additive-gp", "gmr", "none"):
        assert f"  {name}: " in out
    assert "residual_tol=0.05 (float) [u/s]" in out and "n_components=8" in out


def test_suite_with_two_learners_stores_a_run_of_each(tmp_path, capsys):
    out = tmp_path / "store"
    argv = ["suite", "--tasks", "reach-obstacle-v1", "--arms", "wam", "--teachers", "perfect"]
    argv += ["--learners", "none,gpmds", "--seeds", "0", "--workers", "1", "--out", str(out)]
    argv += ["--set", "max_episodes=1", "--set", "eval_starts=[[0.5, 0.1, 0.26]]"]
    assert main(argv) == 0
    docs = [json.loads(p.read_text()) for p in sorted(out.glob("*.json"))]
    assert sorted(d["learner"] for d in docs) == ["gpmds", "none"]
    assert {p.name.split("_")[3] for p in out.glob("*.json")} == {"gpmds", "none"}
    none = next(d for d in docs if d["learner"] == "none")
    assert none["points_kept"] == 0
    table = capsys.readouterr().out
    assert "learner" in table and "none" in table


def test_an_entry_point_learner_is_listed_and_runs(tmp_path):
    write_distribution(tmp_path, "lmds_damped_cli", "0.1", ["damped = lmds_damped_cli:make_damped"])
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "MUJOCO_GL": "disable"}
    cli = [sys.executable, "-m", "envs.cli"]
    listed = subprocess.run([*cli, "list"], env=env, capture_output=True, text=True, check=True)
    assert "damped [lmds_damped_cli 0.1]: The original DS slowed down" in listed.stdout
    assert "factor=0.5 (float)" in listed.stdout
    path = tmp_path / "run.json"
    argv = ["run", "reach-obstacle-v1", "--learner", "damped", "--learner-set", "factor=0.8"]
    done = subprocess.run(
        [*cli, *argv, *FAST, "--json", str(path)], env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    doc = json.loads(path.read_text())
    assert doc["learner"] == "damped" and doc["learner_settings"] == {"factor": 0.8}
    assert doc["points_kept"] > 0  # it took every correction pair
    bad = subprocess.run(
        [*cli, *argv[:3], "damped", "--learner-set", "gain=1"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "valid: factor" in bad.stderr


def test_lasa_runs_the_named_learner_without_the_stability_check(tmp_path, capsys):
    path = tmp_path / "lasa.json"
    argv = ["lasa", "--shapes", "Sshape", "--learner", "none", "--no-stability"]
    assert main([*argv, "--workers", "1", "--json", str(path)]) == 0
    doc = json.loads(path.read_text())
    assert doc["learner"] == "none" and doc["learner_settings"] == {}
    assert [r["method"] for r in doc["results"]] == ["none", "linear"]
    assert all(not r.get("stability") for r in doc["results"])
    assert doc["results"][0]["points_kept"] == 0
