"""``lmds-bench table`` (envs/commands/table.py) on stores made from two real short runs.

The module's store holds two real runs of reach-obstacle-v1 (WAM, seed 0, perfect
teacher, two evaluation starts): GP-MDS, which converges and is solved, and the ``none``
learner, whose loop converges on the teacher's save but fails the evaluation. Two more
GP-MDS records are the real one with the fields the table aggregates changed (so the
expected figures are known by hand), and one is an ``error`` record as the sweep store
writes it. LASA tables read the committed ``lmds-bench lasa`` document of
docs/report-example.
"""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path
from typing import Any

import pytest

from envs.commands.table import add_table, build_table, cmd_table, main
from envs.exceptions import ConfigError, UnknownNameError

REPO = Path(__file__).resolve().parents[2]
LASA_DOC = REPO / "docs" / "report-example" / "inputs" / "lasa.json"
CONFIG = {"eval_starts": [[0.475, 0.1, 0.26], [0.525, 0.1, 0.26]]}


def _write(folder: Path, name: str, doc: dict[str, Any]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(json.dumps(doc))


@pytest.fixture(scope="module")
def runs() -> dict[str, dict[str, Any]]:
    from envs.teaching.loop import run_task

    out = {}
    for learner in ("gpmds", "none"):
        out[learner] = run_task(
            "reach-obstacle-v1", "wam", 0, "perfect", CONFIG, episodes=4, learner=learner
        ).to_dict()
    return out


@pytest.fixture(scope="module")
def store(runs, tmp_path_factory) -> Path:
    g, n = runs["gpmds"], runs["none"]
    assert (g["converged"], g["solved"], g["evaluation_success_rate"]) == (True, True, 1.0)
    assert (n["converged"], n["solved"], n["evaluation_success_rate"]) == (True, False, 0.0)
    root = tmp_path_factory.mktemp("table") / "a"
    _write(root, "g0.json", g)
    _write(root, "n0.json", n)
    changed = {"success": True, "converged": True}
    _write(
        root,
        "g1.json",
        {
            **g,
            **changed,
            "seed": 1,
            "episodes_to_convergence": 5,
            "solved": False,
            "evaluation_success_rate": 0.5,
        },
    )
    _write(
        root,
        "g2.json",
        {
            **g,
            **changed,
            "seed": 2,
            "episodes_to_convergence": 10,
            "solved": True,
            "evaluation_success_rate": 1.0,
        },
    )
    error = {k: g[k] for k in ("task", "arm", "teacher", "learner", "learner_settings", "config")}
    error.update(seed=3, run_status="error", error={"type": "RuntimeError", "message": "boom"})
    _write(root, "g3.json", error)
    _write(root, "notes.json", {"not": "a result"})
    return root


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="lmds-bench")
    add_table(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["table", *argv])


def _doc(*argv: str) -> dict[str, Any]:
    return build_table(_args(*argv, "--format", "json"))[1]


def _rows(doc: dict[str, Any]) -> dict[tuple[str, ...], dict[str, Any]]:
    return {tuple(r["key"].values()): r["values"] for r in doc["rows"]}


def test_the_default_table_is_per_task_arm_teacher_and_learner_with_the_reports_figures(store):
    doc = _doc(str(store))
    assert doc["group"] == ["task", "arm", "teacher", "learner"]  # two learners in the store
    assert [tuple(r["key"].values()) for r in doc["rows"]] == [
        ("reach-obstacle-v1", "wam", "perfect", "gpmds"),
        ("reach-obstacle-v1", "wam", "perfect", "none"),
    ]
    g, n = _rows(doc).values()
    assert (g["runs"], g["failed"], n["runs"], n["failed"]) == (3, 1, 1, 0)
    assert g["converged"] == 1.0 and g["solved"] == pytest.approx(2 / 3)
    assert g["eval_success"] == pytest.approx((1.0 + 0.5 + 1.0) / 3)
    assert g["episodes"] == 5  # the median of 3, 5 and 10 ...
    assert (n["converged"], n["solved"], n["eval_success"], n["points"]) == (1.0, 0.0, 0.0, 0)
    assert (doc["records"], doc["failed"], doc["duplicates"]) == (5, 1, 0)


def test_named_and_path_metrics(store, runs):
    g = runs["gpmds"]
    doc = _doc(
        str(store),
        "--where",
        "learner=gpmds",
        "--group",
        "learner",
        "--metric",
        "episodes_mean,eval_passed,teacher_time,evaluation.success:sum,"
        "metrics.train_episodes:max,timings.total_s:min",
    )
    (row,) = _rows(doc).values()
    assert row["episodes_mean"] == pytest.approx((3 + 5 + 10) / 3)  # ... and their mean
    passed = sum(e["success"] for e in g["evaluation"])
    assert row["eval_passed"] == f"{3 * passed}/{3 * len(g['evaluation'])}"
    assert row["evaluation.success:sum"] == 3 * passed
    assert row["metrics.train_episodes:max"] == g["metrics"]["train_episodes"]
    assert row["teacher_time"] == pytest.approx(g["correction_time_s"])
    assert row["timings.total_s:min"] == pytest.approx(g["timings"]["total_s"])


def test_selection_order_sort_limit_and_total(store):
    doc = _doc(
        str(store),
        "--where",
        "learner=none,gpmds",
        "--seeds",
        "0",
        "--total",
        "--group",
        "learner,seed",
        "--metric",
        "runs,solved",
    )
    assert list(_rows(doc)) == [("none", "0"), ("gpmds", "0"), ("all", "all")]  # --where order
    assert _rows(doc)[("all", "all")] == {"runs": 2, "solved": 0.5}
    doc = _doc(
        str(store),
        "--where",
        "learner=gpmds",
        "--group",
        "seed",
        "--metric",
        "eval_success",
        "--sort",
        "eval_success",
        "--limit",
        "2",
    )
    assert list(_rows(doc)) == [("1",), ("0",)]  # 0.5 first; seed 3 failed: no figure, last
    doc = _doc(str(store), "--group", "seed", "--metric", "runs", "--sort", "runs", "--reverse")
    assert list(_rows(doc))[-1] == ("3",) and _rows(doc)[("3",)]["runs"] == 0


def test_markdown_names_the_command_that_regenerates_it(store, capsys):
    assert main([str(store), "--metric", "runs,solved", "--format", "markdown"]) == 0
    text = capsys.readouterr().out
    first = text.splitlines()[0]
    assert first.startswith("Generated by `lmds-bench table ") and "5 runs, 1 failed" in first
    command = first.split("`")[1]
    assert "--group task,arm,teacher,learner --metric runs,solved" in command
    assert text.splitlines()[2:4] == [
        "| task | arm | teacher | learner | runs | solved |",
        "|---|---|---|---|---|---|",
    ]
    assert "| reach-obstacle-v1 | wam | perfect | none | 1 | 0% |" in text
    assert main(shlex.split(command)[2:]) == 0
    assert capsys.readouterr().out == text


def test_text_aligns_keys_left_and_figures_right(store):
    text, _ = build_table(_args(str(store), "--metric", "runs,episodes"))
    head, rule, g, n = text.splitlines()[:4]
    assert head.startswith("task               arm  teacher  learner  runs  episodes to")
    assert set(rule) == {"-"} and len(rule) == len(head) == len(g) == len(n)
    assert g.split()[-2:] == ["3", "5.0"] and n.split()[-2:] == ["1", "1.0"]
    assert g.startswith("reach-obstacle-v1  wam  perfect  gpmds  ")


def test_a_run_in_two_stores_counts_once(store, runs, tmp_path):
    _write(tmp_path / "b", "copy.json", runs["gpmds"])
    doc = _doc(str(store), str(tmp_path / "b"), "--metric", "runs")
    assert (doc["records"], doc["duplicates"]) == (5, 1)


def test_lasa_tables_are_the_benchmarks_summary_per_group(tmp_path):
    lasa = json.loads(LASA_DOC.read_text())
    _write(tmp_path / "lasa", "lasa.json", lasa)
    doc = _doc(str(tmp_path / "lasa"), "--kind", "lasa")
    assert doc["group"] == ["method"]
    for (method,), values in _rows(doc).items():
        s = lasa["summary"][method]
        assert values["success_id"] == pytest.approx(s["success_rate_id"])
        assert values["mrd_ood"] == pytest.approx(s["mean_reference_distance_ood"])
        assert values["mse_heldout"] == pytest.approx(s["velocity_mse_heldout_median"])
        assert values["learn_ms"] == pytest.approx(1e3 * s["learn_s_mean"])
    doc = _doc(
        str(tmp_path / "lasa"),
        "--kind",
        "lasa",
        "--where",
        "method=gpmds",
        "--group",
        "shape",
        "--metric",
        "mse_heldout",
        "--sort",
        "mse_heldout",
        "--reverse",
    )
    mse = {r["shape"]: r["velocity_mse_heldout"] for r in lasa["results"] if r["method"] == "gpmds"}
    assert [r["key"]["shape"] for r in doc["rows"]] == sorted(mse, key=mse.get, reverse=True)
    with pytest.raises(ConfigError, match="LASA results have no seeds"):
        _doc(str(tmp_path / "lasa"), "--kind", "lasa", "--seeds", "0")


def test_bad_input_is_one_typed_error(store, tmp_path, capsys):
    with pytest.raises(UnknownNameError, match=r"unknown run metric 'solve'.*metrics\.train"):
        _doc(str(store), "--metric", "solve")
    with pytest.raises(UnknownNameError, match="unknown key 'teachr'"):
        _doc(str(store), "--group", "teachr")
    with pytest.raises(ConfigError, match="not a folder"):
        _doc(str(tmp_path / "missing"))
    with pytest.raises(ConfigError, match=r"no task runs .* need --kind lasa"):
        _doc(str(store), "--where", "task=polish-v2")
    with pytest.raises(ConfigError, match="--where expects KEY=VALUE"):
        _doc(str(store), "--where", "task")
    with pytest.raises(ConfigError, match="--sort 'points' is not among the metrics"):
        _doc(str(store), "--metric", "runs", "--sort", "points")
    assert main([str(store), "--metric", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lmds-bench table: error: --metric: unknown") and err.count("\n") == 1


def test_out_writes_the_file_and_block_replaces_only_its_block(store, tmp_path):
    page = tmp_path / "results.md"
    page.write_text("# Results\n\nProse kept.\n")
    argv = [str(store), "--format", "markdown", "--out", str(page), "--block", "reach"]
    assert cmd_table(_args(*argv, "--metric", "runs")) == 0
    first = page.read_text()
    assert first.startswith("# Results\n\nProse kept.\n\n<!-- lmds-bench table reach -->\n")
    assert first.endswith("<!-- /lmds-bench table reach -->\n") and "--block reach" in first
    page.write_text(first + "\nAfter the table.\n")
    assert cmd_table(_args(*argv, "--metric", "solved")) == 0
    second = page.read_text()
    assert second.count("<!-- lmds-bench table reach -->") == 1
    assert "| solved |" in second and "| runs |" not in second
    assert second.startswith("# Results\n\nProse kept.\n") and second.endswith("After the table.\n")
    whole = tmp_path / "sub" / "table.txt"
    with pytest.raises(UnknownNameError):
        cmd_table(_args(str(store), "--metric", "nope", "--out", str(whole)))
    assert not whole.exists() and [p.name for p in tmp_path.iterdir()] == ["results.md"]
    assert cmd_table(_args(str(store), "--out", str(whole))) == 0
    assert whole.read_text().splitlines()[0].startswith("task ")
    with pytest.raises(ConfigError, match="--block NAME needs --out"):
        cmd_table(_args(str(store), "--block", "x"))


def test_scripts_holds_only_the_main_job_and_the_tools():
    assert sorted(p.name for p in (REPO / "scripts").iterdir()) == [
        "bench.sh",
        "check_latest.sh",
        "check_lock.py",
        "lock.sh",
        "mutation.sh",
        "mutation_score.py",
        "render_recordings.py",
        "setup.sh",
        "setup_render.sh",
        "test.sh",
    ]
