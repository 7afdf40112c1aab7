"""The report on version 2 result documents (RunResult.to_dict): the headline reads solved
and evaluation rates, never the converged rate; figures fit a screen; learners keep
their colour."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from envs.outputs.report import make_report
from envs.outputs.report_data import load_results, summarise
from envs.outputs.report_plots import Palette, _plot_headline

TASKS = ("lasa-arm-v1", "lasa-arm-v2", "polish-v1", "polish-v2", "reach-obstacle-v1",
         "reach-obstacle-v2")  # fmt: skip
LEARNERS = ("gpmds", "gpmds-dense", "additive-gp", "gmr", "seds", "lpv-ds", "none")


def _run(task: str, arm: str, learner: str, seed: int, *, converged: bool, rate: float) -> dict:
    """A version 2 document (``RunResult.to_dict`` of result_version 2), made-up figures."""
    eps = 3 if converged else 5
    return {
        "result_version": 2,
        "task": task,
        "arm": arm,
        "seed": seed,
        "teacher": "perfect",
        "learner": learner,
        "learner_settings": {},
        "config": {"max_episodes": 5},
        "geometry": {},
        "converged": converged,
        "solved": converged and rate >= 0.8,
        "episodes_to_convergence": eps if converged else None,
        "unabsorbed_corrections": 0,
        "correction_time_s": 2.0,
        "points_kept": 0 if learner == "none" else 40 + seed,
        "metrics": {"eval_final_distance_m_mean": 0.01},
        "evaluation_success_rate": rate,
        "episodes": [
            {
                "episode": e,
                "phase": "train",
                "success": converged and e == eps - 1,
                "points_total": 0 if learner == "none" else 10 * (e + 1) + seed,
                "correction_time_s": 1.0 / (e + 1),
                "tracking_error_mean": 0.01 * (e + 1),
            }
            for e in range(eps)
        ],
        "evaluation": [],
        "timings": {"total_s": 1.0, "learning_s": 0.1, "query_s": 0.001, "queries": 100},
        "versions": {"lmds-bench": "0.1.0"},
    }


@pytest.fixture()
def store(tmp_path) -> Path:
    """lasa-arm-v2: the complaint's case, ``none`` converges on both seeds (the teacher
    saves it) but passes 6 % of its evaluation; gpmds is solved; seds converges on one
    seed and passes 50 %."""
    root = tmp_path / "store"
    root.mkdir()
    cases = {
        "gpmds": [(True, 1.0), (True, 0.9)],
        "none": [(True, 0.0), (True, 0.125)],
        "seds": [(True, 0.5), (False, 0.5)],
    }
    for learner, runs in cases.items():
        for seed, (converged, rate) in enumerate(runs):
            for arm in ("kuka", "wam"):
                doc = _run("lasa-arm-v2", arm, learner, seed, converged=converged, rate=rate)
                (root / f"{learner}_{arm}_{seed}.json").write_text(json.dumps(doc))
    return root


def test_version_2_documents_are_read_as_they_are(store):
    runs = load_results(store).runs
    assert len(runs) == 12 and all(r["result_version"] >= 2 for r in runs)
    assert not any("success" in r or "episodes_to_success" in r for r in runs)
    none = summarise([r for r in runs if r["learner"] == "none" and r["arm"] == "wam"])
    assert none.converged == (2, 2) and none.solved == (0, 2) and none.solved_derived == 0
    assert none.evaluation == pytest.approx(0.0625)


def test_the_page_reads_solved_and_evaluation_not_converged(store, tmp_path):
    out = tmp_path / "out"
    md = make_report(store, out).read_text()
    # at a glance: solved / runs and evaluation; ``none`` converged twice, solved never
    head = "| task / teacher | arm | gpmds | seds | none |"
    assert head in md
    assert "| lasa-arm-v2 / perfect | wam | **2/2** · 95% | 0/2 · 50% | 0/2 · 6% |" in md
    # the run table says converged and solved apart; a run that solved nothing says no
    assert "| lasa-arm-v2 | wam | perfect | none | 0 | yes | 3 | no | 0% | 0 | 2 |" in md
    assert "| lasa-arm-v2 | wam | perfect | seds | 1 | no | – | no | 50% |" in md
    # the learners' table: converged, solved, evaluation, episodes to convergence
    assert "| none | wam | 2 | 100% | 0% | 6% | 3.0 |" in md
    assert "| seds | kuka | 2 | 50% | 0% | 50% | 3.0 |" in md
    assert "episodes to success" not in md and "run(s) record no `solved`" not in md
    for png in (
        "success.png",
        "episodes_to_convergence.png",
        "learning_points.png",
        "learning_tracking_error.png",
        "learning_teacher_time.png",
        "learners_lasa-arm-v2_perfect.png",
        "learners_ranking.png",
        "learners_eval_intervals.png",  # two seeds per stratum: intervals to draw
    ):
        assert f"]({png})" in md, png
        with Image.open(out / png) as im:
            assert im.width <= 1600 and im.height <= 1000, (png, im.size)


def test_one_seed_per_stratum_draws_no_empty_intervals(store, tmp_path):
    from envs.outputs.report_learners import interval_section

    one_seed = [r for r in load_results(store).runs if r["seed"] == 0]
    md = "\n".join(interval_section(one_seed, tmp_path))
    assert "learners_ranking.png" in md and "learners_eval_intervals.png" not in md
    assert "the intervals have no width" in md
    assert not (tmp_path / "learners_eval_intervals.png").exists()


def test_the_headline_of_six_tasks_and_seven_learners_fits_a_screen(tmp_path):
    runs = [
        {**_run(t, arm, n, 0, converged=True, rate=0.5), "_file": "x"}
        for t in TASKS
        for arm in ("kuka", "wam")
        for n in LEARNERS
    ]
    with Image.open(_plot_headline(runs, tmp_path / "h.png", Palette.of(runs))) as im:
        assert 1000 <= im.width <= 1600 and 600 <= im.height <= 1000, im.size


def test_learners_keep_their_colour_across_reports():
    a = Palette(("gpmds", "none"), ("wam",))
    b = Palette(tuple(LEARNERS) + ("custom", "zeta"), ("kuka", "wam"))
    assert a.color("gpmds") == b.color("gpmds") and a.color("none") == b.color("none")
    colours = [b.color(n) for n in b.learners]
    assert len(set(colours)) == len(colours)  # nine learners, nine colours
    assert b.hatch("kuka") != b.hatch("wam") and b.marker("kuka") != b.marker("wam")


def test_the_solved_threshold_is_the_loops():
    from envs.outputs.report_data import SOLVED_EVALUATION_RATE
    from envs.teaching.loop import SOLVED_EVALUATION_RATE as LOOP

    assert SOLVED_EVALUATION_RATE == LOOP
