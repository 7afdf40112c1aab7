"""GP-MDS over sessions: what a new session's points leave unchanged (docs/sessions.md).

The posterior mean at x is ``k(x, X) alpha`` with ``alpha = (K + s2 I)^-1 Y`` over every
kept point. A new session's points change nothing at x when x is farther than the
locality radius c from every new point *and* the new points are farther than c from
every earlier point (the kernel matrix is then block diagonal, so the earlier weights
keep their values): M(x) equals its value before bit for bit, since the weights are
solved and the means summed in a fixed order in which the new points' exact zeros change
nothing (lmds/_gp.py); at points farther than c from every point, old and new, M == I.
When a new point lies within c of an earlier point, the earlier weights change and M
moves even at points farther than c from every new point.
"""

from __future__ import annotations

import numpy as np
import pytest

from lmds import GPMDS, LinearDS


def _queries(m: GPMDS, E: np.ndarray) -> dict[str, np.ndarray]:
    theta, kappa = m.parameters_batch(E)
    return {
        "theta": theta,
        "kappa": kappa,
        "M": np.array([m.modulation(e) for e in E]),
        "velocity": np.array([m.velocity(e) for e in E]),
        "velocity_batch": m.velocity_batch(E),
    }


def _min_dist(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.min(np.linalg.norm(A[:, None, :] - B[None, :, :], axis=2), axis=1)


def _session(rng, centre, n, spread=0.05):
    d = len(centre)
    return centre + rng.normal(0.0, spread, (n, d)), rng.normal(0.0, 1.0, (n, d))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", range(6))
def test_a_session_far_from_the_earlier_data_leaves_m_unchanged_beyond_the_radius(dim, seed):
    rng = np.random.default_rng([25, seed, dim])
    m = GPMDS(LinearDS(np.zeros(dim)), lengthscale=0.1, noise_var=0.01)
    c = m.locality_radius
    a = np.zeros(dim)
    a[0] = 1.0
    X1, V1 = _session(rng, a, 40)
    m.add_demonstration(X1, V1)
    E = a + rng.normal(0.0, 0.35, (400, dim))  # the earlier session's evaluation points
    before = _queries(m, E)
    b = a.copy()
    b[1] = 1.2 + 0.3 * rng.random()  # a second region, its data farther than c from the first
    X2, V2 = _session(rng, b, 30)
    n0 = m.n_points
    m.add_demonstration(X2, V2)
    new = m.X[n0:]
    assert len(new) > 0 and _min_dist(new, m.X[:n0]).min() > c
    after = _queries(m, E)
    far = _min_dist(E, new) >= c
    untouched = far & (_min_dist(E, m.X[:n0]) >= c)  # M == I before and after
    modulated = far & ~untouched
    assert modulated.sum() > 50 and untouched.sum() > 5
    for key in before:
        b0, b1 = before[key].reshape(len(E), -1), after[key].reshape(len(E), -1)
        assert np.array_equal(b0[far], b1[far]), key  # bit for bit, modulated or not
    assert np.all(before["M"][untouched] == np.eye(dim))
    # and the new session does act near its own points
    assert np.max(np.abs(m.modulation(new[0]) - np.eye(dim))) > 1e-3


@pytest.mark.parametrize("seed", range(4))
def test_a_session_within_the_radius_of_earlier_data_moves_m_beyond_the_radius(seed):
    # the precondition matters: new points within c of earlier points change the earlier
    # weights, so M changes at earlier points farther than c from every new point
    rng = np.random.default_rng([26, seed])
    m = GPMDS(LinearDS(np.zeros(2)), lengthscale=0.1, noise_var=0.01)
    c = m.locality_radius
    X1 = np.stack([np.linspace(0.6, 1.6, 60), np.zeros(60)], axis=1)  # a line of data
    V1 = rng.normal(0.0, 1.0, (60, 2))
    m.add_points(X1, V1)
    x = np.array([0.6, 0.02])  # near the line's left end
    M0 = m.modulation(x)
    X2 = np.array([1.6, 0.0]) + rng.normal(0.0, 0.02, (10, 2))  # at the line's right end
    n0 = m.n_points
    m.add_points(X2, rng.normal(0.0, 1.0, (10, 2)))
    assert _min_dist(x[None], m.X[n0:])[0] > c  # x is far from every new point
    assert np.max(np.abs(m.modulation(x) - M0)) > 1e-6
