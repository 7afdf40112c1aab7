"""The GP core sums its means and solves its weights in a fixed order (lmds/_gp.py), so a
query's value depends on the points with non-zero kernel values only, not on the batch
that shares its call or on the points that cannot reach it."""

from __future__ import annotations

import numpy as np
import pytest

from lmds._gp import IncrementalGP


@pytest.mark.parametrize("seed", range(4))
def test_a_batch_row_equals_the_one_point_query_bit_for_bit_whatever_the_batch(seed):
    # the mean is summed point after point (weighted_sum), so neither the number of rows
    # sharing a call nor BLAS's blocking changes a query's value
    rng = np.random.default_rng([21, seed])
    gp = IncrementalGP(3, 4, lengthscale=0.05, signal_var=1.0, noise_var=0.1)
    gp.add_all(rng.uniform(-0.2, 0.2, (300, 3)), rng.normal(size=(300, 4)))
    Q = rng.uniform(-0.25, 0.25, (40, 3))
    one = np.array([gp.mean(q) for q in Q])
    assert np.count_nonzero(one) > 0
    for K in (1, 2, 3, 7, 40):
        rows = rng.choice(40, K, replace=False)
        assert np.array_equal(gp.mean_batch(Q[rows]), one[rows]), K
    assert np.array_equal(np.signbit(gp.mean_batch(Q)), np.signbit(one))


def test_points_with_zero_kernel_values_change_neither_the_weights_nor_the_mean():
    # a second batch of points farther than the support from the first: the first
    # batch's weights and the mean near it keep every bit
    rng = np.random.default_rng(25)
    gp = IncrementalGP(2, 3, lengthscale=0.05, signal_var=1.0, noise_var=0.1)
    gp.add_all(rng.uniform(0.0, 0.2, (50, 2)), rng.normal(size=(50, 3)))
    alpha0 = gp.alpha.copy()
    Q = rng.uniform(-0.05, 0.25, (200, 2))
    before = gp.mean_batch(Q)
    gp.add_all(rng.uniform(0.5, 0.7, (80, 2)), rng.normal(size=(80, 3)))
    assert np.array_equal(gp.alpha[:50], alpha0)
    assert np.array_equal(gp.mean_batch(Q), before)
    assert np.array_equal(np.array([gp.mean(q) for q in Q]), before)
