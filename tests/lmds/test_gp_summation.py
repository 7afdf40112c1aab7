"""The GP core sums its means and solves its weights in a fixed order (lmds/_gp.py), so a
query's value depends on the points with non-zero kernel values only, not on the batch
that shares its call or on the points that cannot reach it. Compared bit for bit (the
bytes, so that -0.0 and +0.0 differ)."""

from __future__ import annotations

import numpy as np
import pytest

from lmds._gp import _DENSE_SUM, _SPARSE_BATCH, IncrementalGP, sqdist


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


@pytest.mark.parametrize("n", [40, _DENSE_SUM, _DENSE_SUM + 1, 300])  # both one-point sums
@pytest.mark.parametrize("lengthscale", [0.01, 0.05])  # a sparse and a dense batch
@pytest.mark.parametrize("seed", range(2))
def test_a_batch_row_equals_the_one_point_query_bit_for_bit_whatever_the_batch(
    n, lengthscale, seed
):
    # the mean is summed point after point (weighted_sum), so neither the number of rows
    # sharing a call nor BLAS's blocking changes a query's value
    rng = np.random.default_rng([21, seed, n])
    gp = IncrementalGP(3, 4, lengthscale=lengthscale, signal_var=1.0, noise_var=0.1)
    gp.add_all(rng.uniform(-0.2, 0.2, (n, 3)), rng.normal(size=(n, 4)))
    Q = np.vstack([rng.uniform(-0.25, 0.25, (40, 3)), [[5.0, 5.0, 5.0]]])  # one far away
    one = np.array([gp.mean(q) for q in Q])
    assert np.count_nonzero(one) > 0 and _bits(one[-1]) == _bits(np.zeros(4))
    dense = np.count_nonzero(gp.wendland(sqdist(Q, gp.Xt[:, :n]))) > _SPARSE_BATCH * 41 * n
    assert dense == (lengthscale == 0.05)  # both batch sums are checked
    for K in (1, 2, 3, 7, 41):
        rows = rng.choice(41, K, replace=False)
        assert _bits(gp.mean_batch(Q[rows])) == _bits(one[rows]), K


def test_points_with_zero_kernel_values_change_neither_the_weights_nor_the_mean():
    # a second batch of points farther than the support from the first: the first
    # batch's weights and the mean near it keep every bit
    rng = np.random.default_rng(25)
    gp = IncrementalGP(2, 3, lengthscale=0.05, signal_var=1.0, noise_var=0.1)
    gp.add_all(rng.uniform(0.0, 0.2, (50, 2)), rng.normal(size=(50, 3)))
    alpha0 = gp.alpha.copy()
    Q = rng.uniform(-0.05, 0.25, (200, 2))
    before = gp.mean_batch(Q)
    gp.add_all(rng.uniform(0.5, 0.7, (250, 2)), rng.normal(size=(250, 3)))
    assert _bits(gp.alpha[:50]) == _bits(alpha0)
    assert _bits(gp.mean_batch(Q)) == _bits(before)
    assert _bits(np.array([gp.mean(q) for q in Q])) == _bits(before)


def test_a_zero_weight_keeps_its_sign_when_a_far_point_comes():
    # -0.0 - (+0.0 * a) is +0.0 for a < 0: the weights are read as +0.0 either way
    gp = IncrementalGP(2, 2, lengthscale=0.05, signal_var=1.0, noise_var=0.1)
    gp.add_all(np.array([[0.0, 0.0]]), np.array([[-0.0, 1.0]]))
    before = gp.alpha.copy()
    gp.add_all(np.array([[1.0, 1.0]]), np.array([[-1.0, 1.0]]))
    assert _bits(gp.alpha[:1]) == _bits(before)


def test_a_query_whose_squared_distance_overflows_is_zero_not_nan():
    gp = IncrementalGP(3, 2, lengthscale=0.05, signal_var=1.0, noise_var=0.1)
    gp.add_all(np.zeros((1, 3)), np.ones((1, 2)))
    far = np.array([1e200, 0.0, 0.0])  # (1e200)^2 overflows to inf
    with np.errstate(over="ignore"):
        assert _bits(gp.mean(far)) == _bits(np.zeros(2))
        assert _bits(gp.mean_batch(far[None])) == _bits(np.zeros((1, 2)))
