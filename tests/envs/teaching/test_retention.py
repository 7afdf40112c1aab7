"""The arithmetic of sessions and effort curves on hand-made inputs (docs/sessions.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.exceptions import ConfigError
from envs.outputs.report_sessions import _OFFSET, effort_series, mean_matrix, step_mean
from envs.teaching.retention import (
    backward_transfer,
    check_matrix,
    effort_auc,
    matrix_lines,
    negative_backward_transfer,
)


def _p(t: float, s: float) -> dict[str, float]:
    return {"teacher_time_s": t, "success_rate": s}


def test_backward_transfer_is_libero_nbt_with_its_sign_turned():
    R = [[1.0, None, None], [0.5, 1.0, None], [0.0, 0.5, 1.0]]
    # NBT_1 = ((1 - 0.5) + (1 - 0)) / 2 = 0.75, NBT_2 = (1 - 0.5) / 1 = 0.5
    assert negative_backward_transfer(R) == pytest.approx(0.625)
    assert backward_transfer(R) == pytest.approx(-0.625)


def test_an_earlier_session_that_gains_gives_positive_backward_transfer():
    assert backward_transfer([[0.5, None], [1.0, 0.25]]) == pytest.approx(0.5)
    # the diagonal after the last session does not enter
    assert backward_transfer([[0.5, None], [1.0, 0.0]]) == pytest.approx(0.5)


def test_unchanged_retention_gives_zero_not_minus_zero():
    bwt = backward_transfer([[0.75, None, None], [0.75, 1.0, None], [0.75, 1.0, 0.5]])
    assert bwt == 0.0 and math.copysign(1.0, bwt) == 1.0


def test_one_session_has_no_backward_transfer():
    assert backward_transfer([[0.5]]) is None
    assert negative_backward_transfer([[1.0]]) is None
    assert check_matrix([[0.0]]) == 1


@pytest.mark.parametrize(
    ("R", "match"),
    [
        ([], "at least one session"),
        ([[1.0, 0.5], [1.0, 1.0]], r"R\[0\]\[1\] must be null"),
        ([[1.0, None], [None, 1.0]], r"R\[1\]\[0\] must be a success rate"),
        ([[1.0, None], [1.5, 1.0]], r"R\[1\]\[0\] must be a success rate"),
        ([[1.0, None], [True, 1.0]], r"R\[1\]\[0\] must be a success rate"),
        ([[1.0], [1.0, 1.0]], "row 0 has 1 entries, need 2"),
    ],
)
def test_a_malformed_matrix_is_refused(R, match):
    with pytest.raises(ConfigError, match=match):
        backward_transfer(R)


def test_effort_auc_is_the_step_area_over_the_horizon():
    pts = [
        {"teacher_time_s": 0.0, "success_rate": 0.0},
        {"teacher_time_s": 10.0, "success_rate": 0.5},
        {"teacher_time_s": 20.0, "success_rate": 1.0},
    ]
    assert effort_auc(pts, 40.0) == pytest.approx((0.5 * 10 + 1.0 * 20) / 40)
    # full success with no teacher time at all: 1; teacher time beyond the horizon: cut
    assert effort_auc([{"teacher_time_s": 0.0, "success_rate": 1.0}], 5.0) == 1.0
    cut = [_p(0.0, 1.0), _p(50.0, 0.0)]
    assert effort_auc(cut, 40.0) == 1.0
    # a curve that starts late counts 0 before its first point
    late = [{"teacher_time_s": 30.0, "success_rate": 1.0}]
    assert effort_auc(late, 40.0) == pytest.approx(0.25)


def test_effort_auc_refuses_bad_curves():
    with pytest.raises(ConfigError, match="horizon must be positive"):
        effort_auc([], 0.0)
    down = [_p(5.0, 0.0), _p(1.0, 1.0)]
    with pytest.raises(ConfigError, match="teacher time decreases"):
        effort_auc(down, 10.0)
    with pytest.raises(ConfigError, match="not in"):
        effort_auc([{"teacher_time_s": 0.0, "success_rate": 2.0}], 10.0)


def test_the_printed_matrix_shows_nulls_and_the_backward_transfer():
    lines = matrix_lines(
        {
            "retention": [[1.0, None], [0.5, 1.0]],
            "backward_transfer": -0.5,
            "per_session": [
                {
                    "session": 0,
                    "train_episodes": 3,
                    "converged": True,
                    "teacher_time_s": 4.25,
                    "points_added": 20,
                    "points_kept": 20,
                },
            ],
        }
    )
    assert lines[2].split() == ["i=1", "1.00", "-"]
    assert lines[3].split() == ["i=2", "0.50", "1.00"]
    assert "  backward transfer: -0.500" in lines
    assert "teacher 4.2 s" in lines[-1] and "+20 points" in lines[-1]
    one = matrix_lines({"retention": [[0.5]], "backward_transfer": None})
    assert one[-1].endswith("- (one session)")


def test_the_report_averages_matrices_and_step_curves():
    M = mean_matrix([[[1.0, None], [0.0, 1.0]], [[0.5, None], [1.0, 1.0]]])
    assert M == [[0.75, None], [0.5, 1.0]]
    grid = np.array([0.0, 1.0, 2.5, 4.0])
    got = step_mean([[(0.0, 0.0), (2.0, 1.0)], [(1.0, 0.5)]], grid)
    assert got.tolist() == [0.0, 0.25, 0.75, 0.75]


def test_the_effort_plot_holds_early_curves_to_the_axis_end_and_keeps_equal_ones_apart():
    def curve(*pts: tuple[float, float]) -> dict:
        return {"points": [{"teacher_time_s": t, "success_rate": s} for t, s in pts]}

    runs = {
        "gpmds": [curve((0.0, 0.0), (2.0, 1.0))],  # converged after 2 s of teaching
        "gmr": [curve((0.0, 0.0), (2.0, 1.0))],  # the same curve
        "seds": [curve((0.0, 0.0), (5.0, 0.5), (10.0, 0.5))],
    }
    grid, series = effort_series(runs, ["gpmds", "gmr", "seds"], "teacher_time_s")
    assert grid[0] == 0.0 and grid[-1] == pytest.approx(10.5)
    assert series["gpmds"][-1] == pytest.approx(1.0 - _OFFSET)  # held past its last point
    assert series["gmr"][-1] == pytest.approx(1.0)
    assert series["seds"][-1] == pytest.approx(0.5 + _OFFSET)
    assert np.all(series["gmr"] - series["gpmds"] == pytest.approx(_OFFSET))
