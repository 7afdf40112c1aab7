"""The comparison's statistics on hand-checkable cases: IQM, probability of improvement,
the stratified bootstrap (resamples stay within strata, degenerate strata held fixed,
the interval holds the point, same seed same interval) and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from envs.exceptions import ConfigError, EnvsError
from envs.outputs.stats import (
    Interval,
    iqm,
    mean_of_strata,
    probability_of_improvement,
    stratified_bootstrap,
)


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


# ---------------------------------------------------------------------------- point values
def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm(np.arange(1.0, 9.0)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    # the two largest and two smallest of 8 are cut: an outlier does not move it
    assert iqm(np.array([0.0, 0, 0, 0, 0, 0, 0, 100])) == 0.0
    assert iqm(np.array([0.0, 1, 1, 1, 1, 1, 1, 1])) == 1.0
    # fewer than 4 runs: nothing is cut, it is the mean
    assert iqm(np.array([0.0, 0.5, 1.0])) == pytest.approx(0.5)
    # over strata it pools the runs (tasks x seeds)
    assert iqm(np.array([1.0, 2, 3, 4]), np.array([5.0, 6, 7, 8])) == pytest.approx(4.5)
    # leading axes are batches (scipy's vectorised bootstrap)
    batch = np.stack([np.arange(1.0, 9.0), np.arange(1.0, 9.0) * 2])
    np.testing.assert_allclose(iqm(batch), [4.5, 9.0])


def test_mean_of_strata_weighs_every_stratum_the_same():
    # stratum means 1.0 and 0.0, whatever the number of runs in each
    assert mean_of_strata(np.ones(1), np.zeros(9)) == pytest.approx(0.5)
    assert mean_of_strata(np.array([0.0, 1.0])) == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("x", "y", "expected"),
    [
        ([0.9, 1.0], [0.1, 0.2, 0.3], 1.0),  # every X beats every Y
        ([0.1, 0.2], [0.5, 0.6], 0.0),  # never
        ([0.5, 0.5], [0.5], 0.5),  # ties count a half
        ([0.0, 1.0], [0.5], 0.5),  # one win, one loss
        ([1.0, 1.0], [1.0, 0.0], 0.75),  # per X: a tie (0.5) and a win (1)
    ],
)
def test_probability_of_improvement_in_one_stratum(x, y, expected):
    assert probability_of_improvement(np.array(x), np.array(y)) == pytest.approx(expected)


def test_probability_of_improvement_averages_over_strata():
    one, zero = np.ones(2), np.zeros(3)
    # stratum 1: X always better (1); stratum 2: tie everywhere (0.5)
    assert probability_of_improvement(one, zero, one, one) == pytest.approx(0.75)
    with pytest.raises(ConfigError, match="pairs"):
        probability_of_improvement(one, zero, one)


# ---------------------------------------------------------------------------- bootstrap
def test_resamples_stay_within_their_stratum_and_keep_its_size():
    a = np.array([0.0, 1.0, 2.0])
    b = np.array([10.0, 11.0, 12.0, 13.0])
    seen = []

    def statistic(x, y, axis=-1):
        seen.append((x.copy(), y.copy()))
        return np.mean(np.concatenate([x, y], axis=-1), axis=-1)

    res = stratified_bootstrap([a, b], statistic, rng=_rng(), reps=500)
    resampled = seen[1:]  # the first call is the point estimate
    assert sum(x.shape[0] for x, _ in resampled) == 500
    for x, y in resampled:
        assert x.shape[-1] == 3 and y.shape[-1] == 4  # each stratum keeps its run count
        assert np.isin(x, a).all() and np.isin(y, b).all()  # and draws only its own runs
    # so the pooled mean never leaves the range a stratified resample can give
    lo = (3 * a.min() + 4 * b.min()) / 7
    hi = (3 * a.max() + 4 * b.max()) / 7
    assert lo <= res.low <= res.value <= res.high <= hi
    # a pooled bootstrap (runs drawn from a and b together) would reach far wider
    assert res.high - res.low < 2.0


def test_a_two_run_stratum_gives_the_hand_computed_interval():
    # resampled means of [0, 1] are 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4:
    # the 2.5 % and 97.5 % quantiles are 0 and 1
    res = stratified_bootstrap([[0.0, 1.0]], mean_of_strata, rng=_rng(), reps=4000)
    assert (res.value, res.low, res.high) == (0.5, 0.0, 1.0)


@pytest.mark.parametrize(
    "strata",
    [
        [[0.7]],  # one run
        [[0.7], [0.2], [1.0]],  # one run per stratum
        [[0.5, 0.5, 0.5], [1.0, 1.0]],  # all equal within each stratum
    ],
)
def test_degenerate_strata_collapse_the_interval_to_the_point(strata):
    for statistic in (mean_of_strata, iqm):
        res = stratified_bootstrap(strata, statistic, rng=_rng(), reps=200)
        assert res.low == res.value == res.high


def test_a_constant_stratum_is_held_fixed_beside_a_varying_one():
    seen = []

    def statistic(x, y, axis=-1):
        seen.append(x.copy())
        return mean_of_strata(x, y)

    res = stratified_bootstrap([[0.25], [0.0, 1.0]], statistic, rng=_rng(), reps=300)
    assert all((x == 0.25).all() for x in seen)
    # mean of 0.25 and the resampled mean of [0, 1] (0, 0.5 or 1)
    assert (res.value, res.low, res.high) == (0.375, 0.125, 0.625)


@pytest.mark.parametrize("statistic", [mean_of_strata, iqm])
def test_the_interval_holds_the_point_estimate(statistic):
    data = np.random.default_rng(7)
    strata = [data.uniform(0, 1, n) for n in (5, 8, 3, 10)]
    res = stratified_bootstrap(strata, statistic, rng=_rng(), reps=2000)
    assert res.low < res.value < res.high
    assert 0.0 <= res.low and res.high <= 1.0


def test_the_improvement_interval_holds_the_point_and_stays_in_0_1():
    data = np.random.default_rng(3)
    pairs = [data.uniform(0, 1, 6), data.uniform(0, 0.8, 5), data.uniform(0, 1, 4), [0.5, 0.5]]
    res = stratified_bootstrap(pairs, probability_of_improvement, rng=_rng(), reps=2000)
    assert 0.0 <= res.low < res.value < res.high <= 1.0
    certain = stratified_bootstrap(
        [[0.9, 1.0], [0.1, 0.2]], probability_of_improvement, rng=_rng(), reps=500
    )
    assert (certain.low, certain.value, certain.high) == (1.0, 1.0, 1.0)


def test_same_seed_same_interval_another_seed_another():
    strata = [[0.1, 0.4, 0.9, 0.3], [0.8, 0.6, 1.0]]
    a = stratified_bootstrap(strata, iqm, rng=_rng(11), reps=1000)
    b = stratified_bootstrap(strata, iqm, rng=_rng(11), reps=1000)
    c = stratified_bootstrap(strata, iqm, rng=_rng(12), reps=1000)
    assert a == b
    assert a.value == c.value and (a.low, a.high) != (c.low, c.high)
    assert a.to_dict() == {"value": a.value, "low": a.low, "high": a.high}
    assert isinstance(a, Interval)


@pytest.mark.parametrize(
    ("strata", "kwargs", "match"),
    [
        ([], {}, "no strata"),
        ([[0.1, 0.2], []], {}, "stratum 1: expected a non-empty 1-D array"),
        ([[[0.1, 0.2]]], {}, "stratum 0: expected a non-empty 1-D"),
        ([[0.1, np.nan]], {}, "must be finite"),
        ([[0.1, 0.2]], {"reps": 0}, "reps must be an integer >= 1"),
        ([[0.1, 0.2]], {"reps": 2.5}, "reps must be an integer >= 1"),
        ([[0.1, 0.2]], {"confidence": 1.0}, "confidence must be in"),
    ],
)
def test_bad_input_raises_a_config_error(strata, kwargs, match):
    with pytest.raises(ConfigError, match=match) as exc:
        stratified_bootstrap(strata, mean_of_strata, rng=_rng(), **kwargs)
    assert isinstance(exc.value, EnvsError)
