"""The GP-MDS guarantees at their boundaries, in the single-point and the batch paths.

Each test sits just inside and just outside a radius, a limit or a clip, so that a
changed constant or comparison fails here (see docs/testing.md, mutation testing).
"""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from lmds import GPMDS, LinearDS
from lmds.dynamics import LimitCycleDS

# ---------------------------------------------------------------- random models


def model_case(dim, seed, r0, r_id, lengthscale, max_speed, limit_cycle, kappa_max, n):
    """A GP-MDS with the given settings and ``n`` points around the attractor, and queries.

    The queries include points within ``identity_radius``, in the blend up to
    ``min_attractor_distance``, near the support edge (``locality_radius`` from a
    training point, on both sides) and anywhere.
    """
    rng = np.random.default_rng(seed)
    original = (
        LimitCycleDS(np.zeros(2), radius=0.5, angular_speed=1.0)
        if limit_cycle
        else LinearDS(np.zeros(dim), gain=1.0)
    )
    m = GPMDS(
        original,
        lengthscale=lengthscale,
        min_attractor_distance=r0,
        identity_radius=r_id,
        kappa_max=kappa_max,
        max_speed=max_speed,
    )
    X = rng.normal(size=(n, dim))
    X *= (r0 + rng.uniform(0.0, 2.0 * lengthscale, n))[:, None] / np.linalg.norm(X, axis=1)[:, None]
    V = original.velocity_batch(X) * rng.uniform(0.2, 4.0, (n, 1))
    V += rng.normal(scale=0.5, size=(n, dim)) * np.linalg.norm(V, axis=1)[:, None]
    m.add_points(X, V)
    u = rng.normal(size=(6, dim))
    u /= np.linalg.norm(u, axis=1)[:, None]
    radii = np.array([0.0, 0.5 * r_id, r_id, 0.5 * (r_id + r0), r0, 1.5 * r0])
    near_attractor = u * radii[:, None]
    i = rng.integers(0, n, 4)
    w = rng.normal(size=(4, dim))
    w /= np.linalg.norm(w, axis=1)[:, None]
    c = m.locality_radius
    edge = m.X[i] + w * (c * np.array([1.0 - 1e-9, 1.0, 1.0 + 1e-9, 0.999]))[:, None]
    anywhere = rng.uniform(-1.0, 1.0, (6, dim))
    Q = np.vstack([near_attractor, edge, anywhere, m.X[:2]])
    return m, Q


@st.composite
def models(draw):
    """A :func:`model_case` with random settings (2-D to 4-D, radii, speed caps, originals)."""
    dim = draw(st.sampled_from([2, 3, 4]))
    seed = draw(st.integers(0, 2**32 - 1))
    r0 = draw(st.sampled_from([0.05, 0.1, 0.2]))
    r_id = r0 * draw(st.sampled_from([0.0, 0.3, 0.5, 0.9]))
    lengthscale = draw(st.sampled_from([0.05, 0.15, 0.4]))
    max_speed = draw(st.sampled_from([None, 0.3, 1.0]))
    limit_cycle = dim == 2 and not draw(st.booleans())
    kappa_max = draw(st.sampled_from([0.5, 3.0]))
    n = draw(st.integers(1, 12))
    return model_case(dim, seed, r0, r_id, lengthscale, max_speed, limit_cycle, kappa_max, n)


@settings(
    max_examples=15 if os.environ.get("HYPOTHESIS_PROFILE") == "mutation" else 40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(models())
# settings at the ends of the drawn ranges: no identity ball with the smallest radius,
# lengthscale and caps and a single point (the 2-D limit cycle, 4-D); the largest radii,
# lengthscale and kappa_max with 12 points (2-D, 4-D); 3-D at the largest seed
@example(model_case(2, 0, 0.05, 0.0, 0.05, 0.3, True, 0.5, 1))
@example(model_case(2, 1, 0.2, 0.18, 0.4, None, False, 3.0, 12))
@example(model_case(3, 2**32 - 1, 0.1, 0.05, 0.15, 1.0, False, 0.5, 12))
@example(model_case(4, 7, 0.2, 0.18, 0.4, None, False, 3.0, 12))
@example(model_case(4, 3, 0.05, 0.0, 0.05, 0.3, False, 0.5, 1))
def test_batch_queries_equal_single_point_queries(case):
    m, Q = case
    V = m.velocity_batch(Q)
    theta, kappa = m.parameters_batch(Q)
    for q, v, th, k in zip(Q, V, theta, kappa, strict=True):
        p = m.parameters(q)
        np.testing.assert_allclose(th, p.theta, rtol=1e-12, atol=1e-15)
        assert k == pytest.approx(p.kappa, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(v, m.velocity(q), rtol=1e-12, atol=1e-15)
        if m.hyperparameters.max_speed is None:
            g = m.modulation(q) @ m.original.velocity(q)
            np.testing.assert_allclose(g, v, rtol=1e-10, atol=1e-12)
    # identity within identity_radius of x*, in both paths
    r = np.linalg.norm(Q - m.attractor, axis=1)
    inside = r <= m.identity_radius
    assert inside.any()
    assert np.all(theta[inside] == 0.0) and np.all(kappa[inside] == 0.0)


# ---------------------------------------------------------------- identity at x*


def _rotating_model(**kw):
    """A 2-D model with one point at (0.1, 0) that asks for a quarter turn, twice as fast."""
    f = LinearDS(np.zeros(2), gain=1.0)
    m = GPMDS(f, lengthscale=0.2, noise_var=0.01, **kw)
    x = np.array([[0.1, 0.0]])
    v = 2.0 * np.array([[0.0, -0.1]])  # f(x) = (-0.1, 0) turned by +90 deg, doubled
    assert m.add_points(x, v) == 1
    return m


@pytest.mark.parametrize("batch", [False, True])
def test_identity_blend_at_its_two_radii(batch):
    m = _rotating_model(min_attractor_distance=0.05, identity_radius=0.02)

    def params(q):
        if batch:
            th, k = m.parameters_batch(np.asarray(q)[None])
            return th[0], k[0]
        p = m.parameters(np.asarray(q))
        return p.theta, p.kappa

    raw = m._gp.mean(np.array([0.05, 0.0]))
    for r in (0.0, 0.01, 0.02):  # up to identity_radius: exactly the identity
        th, k = params([r, 0.0])
        assert th[0] == 0.0 and k == 0.0, r
    th, k = params([0.02 * (1 + 1e-6), 0.0])  # just past it: switched on
    assert 0.0 < th[0] < 1e-12
    # full strength from min_attractor_distance on, in between strictly weaker
    th, k = params([0.05, 0.0])
    assert th[0] == raw[0]
    th_mid, _ = params([0.035, 0.0])
    raw_mid = m._gp.mean(np.array([0.035, 0.0]))
    assert th_mid[0] == pytest.approx(0.5 * raw_mid[0], rel=1e-12)  # smootherstep(1/2) = 1/2
    th_in, _ = params([0.049, 0.0])
    assert 0.0 < th_in[0] < m._gp.mean(np.array([0.049, 0.0]))[0]


def test_identity_velocity_and_matrix_near_the_attractor():
    m = _rotating_model(min_attractor_distance=0.05)
    q = np.array([0.0, 0.024])  # inside identity_radius = 0.025
    f = m.original.velocity(q)
    np.testing.assert_array_equal(m.velocity(q), f)
    np.testing.assert_array_equal(m.velocity_batch(q[None])[0], f)
    np.testing.assert_array_equal(m.modulation(q), np.eye(2))
    q = np.array([0.0, 0.026])  # past it: the modulation acts
    assert not np.array_equal(m.velocity_batch(q[None])[0], m.original.velocity(q))
    assert not np.array_equal(m.velocity(q), m.original.velocity(q))


# ---------------------------------------------------------------- locality


@pytest.mark.parametrize(("dim", "m_exp"), [(2, 4), (3, 4), (4, 5), (5, 5)])
def test_locality_radius_is_the_wendland_support(dim, m_exp):
    m = GPMDS(LinearDS(np.zeros(dim)), lengthscale=0.15)
    assert m.locality_radius == 0.15 * math.sqrt(m_exp * (m_exp + 1))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("batch", [False, True])
def test_kernel_support_ends_exactly_at_locality_radius(dim, batch):
    f = LinearDS(np.zeros(dim), gain=1.0)
    m = GPMDS(f, lengthscale=0.1, noise_var=0.01)
    xi = np.zeros(dim)
    xi[0] = 1.0
    vi = -2.0 * xi[::-1] - xi  # rotated and faster
    m.add_points(xi[None], vi[None])
    c = m.locality_radius
    axis = np.zeros(dim)
    axis[-1] = 1.0

    def params(q):
        if batch:
            th, k = m.parameters_batch(q[None])
            return th[0], k[0]
        p = m.parameters(q)
        return p.theta, p.kappa

    for s in (1.0 + 1e-6, 1.001, 1.5):  # at and beyond the support: exactly the identity
        th, k = params(xi + s * c * axis)
        assert np.all(th == 0.0) and k == 0.0, s
    for s in (1.0 - 1e-3, 0.99, 0.9):  # just inside: the kernel is positive
        th, k = params(xi + s * c * axis)
        assert np.any(th != 0.0) and k != 0.0, s


def test_wendland_values_and_curvature():
    m = GPMDS(LinearDS(np.zeros(2)), lengthscale=0.2, signal_var=2.0)
    c = m.locality_radius
    r = np.array([0.0, 0.25, 0.5, 0.75]) * c
    t = 1.0 - r / c
    expected = 2.0 * t**4 * (4.0 * r / c + 1.0)
    np.testing.assert_allclose(m._gp.kernel_from_r2(r**2), expected, rtol=1e-14, atol=0)
    # the curvature at 0 equals that of exp(-r^2 / (2 l^2)): k(h) ~ s (1 - h^2 / (2 l^2))
    h = 1e-4
    k = m._gp.kernel_from_r2(np.array([h * h]))[0]
    assert (2.0 - k) / 2.0 == pytest.approx(h * h / (2 * 0.2**2), rel=1e-3)


# ---------------------------------------------------------------- speed cap and clips


@pytest.mark.parametrize("batch", [False, True])
def test_max_speed_caps_the_speed_and_keeps_the_direction(batch):
    f = LinearDS(np.zeros(2), gain=1.0)
    m = GPMDS(f, lengthscale=0.2, max_speed=0.5)
    m.add_points(np.array([[0.6, 0.0]]), np.array([[0.0, -1.2]]))  # faster, turned

    def vel(q):
        return m.velocity_batch(q[None])[0] if batch else m.velocity(q)

    free = GPMDS(f, lengthscale=0.2)
    free.add_points(np.array([[0.6, 0.0]]), np.array([[0.0, -1.2]]))
    for q in (np.array([0.6, 0.0]), np.array([3.0, 0.0]), np.array([0.55, 0.1])):
        g = free.velocity(q)
        assert np.linalg.norm(g) > 0.5
        v = vel(q)
        assert np.linalg.norm(v) == pytest.approx(0.5, rel=1e-12)
        np.testing.assert_allclose(v / np.linalg.norm(v), g / np.linalg.norm(g), rtol=1e-12)
    slow = np.array([-0.45, 0.0])  # |f| = 0.45 < 0.5, far from the data: unchanged
    np.testing.assert_allclose(vel(slow), f.velocity(slow), rtol=0, atol=0)
    edge = np.array([-0.5 * (1 - 1e-9), 0.0])
    np.testing.assert_array_equal(vel(edge), f.velocity(edge))


def test_kappa_targets_are_clipped_to_floor_and_max():
    f = LinearDS(np.zeros(2), gain=1.0)
    m = GPMDS(f, kappa_max=3.0, kappa_floor=-0.8, min_attractor_distance=0.05)
    X = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [0.7, 0.7]])
    F = f.velocity_batch(X)
    scale = np.array([20.0, 4.0, 3.9, 0.1, 0.3])
    assert m.add_points(X, F * scale[:, None]) == 5
    kappa = m.targets[:, -1]
    np.testing.assert_allclose(kappa, [3.0, 3.0, 2.9, -0.8, -0.7], rtol=1e-12)


def test_points_within_min_attractor_distance_are_dropped():
    f = LinearDS(np.zeros(2), gain=1.0)
    m = GPMDS(f, min_attractor_distance=0.1)
    X = np.array([[0.1 * (1 - 1e-9), 0.0], [0.1, 0.0], [0.0, 0.1 * (1 + 1e-9)]])
    assert m.add_points(X, -2.0 * X) == 2
    np.testing.assert_array_equal(m.X, X[1:])


# ---------------------------------------------------------------- hyperparameters


@pytest.mark.parametrize("change", [{"lengthscale": 0.3}, {"signal_var": 2.5}, {"noise_var": 0.02}])
def test_set_hyperparameters_refactorises_on_each_kernel_setting(change):
    f = LinearDS(np.zeros(2), gain=1.0)
    rng = np.random.default_rng(3)
    X = rng.uniform(-1.0, 1.0, (15, 2))
    V = f.velocity_batch(X) @ np.array([[0.0, 1.0], [-1.0, 0.0]]) * 1.5
    base = {"lengthscale": 0.2, "signal_var": 1.0, "noise_var": 0.1}
    m = GPMDS(f, **base)
    m.add_points(X, V)
    m.set_hyperparameters(**change)
    fresh = GPMDS(f, **{**base, **change})
    fresh.add_points(X, V)
    Q = rng.uniform(-1.0, 1.0, (50, 2))
    np.testing.assert_allclose(m.velocity_batch(Q), fresh.velocity_batch(Q), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(m._gp.alpha, fresh._gp.alpha, rtol=1e-10, atol=1e-12)


def test_set_hyperparameters_selection_thresholds():
    m = GPMDS(LinearDS(np.zeros(2)))
    m.set_hyperparameters(angle_tol=0.3, speed_tol=0.05)
    hp = m.hyperparameters
    assert (hp.angle_tol, hp.speed_tol) == (0.3, 0.05)
    m.set_hyperparameters()
    assert (m.hyperparameters.angle_tol, m.hyperparameters.speed_tol) == (0.3, 0.05)


# ---------------------------------------------------------------- persistence


def test_saved_model_holds_float64_state_and_reloads_bit_for_bit(tmp_path):
    f = LinearDS(np.zeros(3), gain=1.0)
    rng = np.random.default_rng(5)
    X = rng.uniform(-1.0, 1.0, (20, 3))
    m = GPMDS(f, lengthscale=0.3)
    m.add_points(X, -X + rng.normal(scale=0.3, size=X.shape))
    path = tmp_path / "m.npz"
    m.save(path)
    with np.load(path) as data:
        for name in ("X", "Y", "L", "z", "alpha"):
            assert data[name].dtype == np.float64, name
        np.testing.assert_array_equal(data["X"], m.X)
    back = GPMDS.load(path)
    Q = rng.uniform(-1.5, 1.5, (40, 3))
    np.testing.assert_array_equal(back.velocity_batch(Q), m.velocity_batch(Q))
    np.testing.assert_array_equal(back._gp.alpha, m._gp.alpha)
    assert back.hyperparameters == m.hyperparameters


# ---------------------------------------------------------------- the 2-D angle pi


def test_anti_parallel_2d_target_angle_is_plus_pi():
    f = LinearDS(np.zeros(2), gain=1.0)
    # f(1, -0) = (-1, 0) against (1, 0): the cross product is -0.0 and arctan2 gives -pi,
    # which the targets map to +pi (angles in (-pi, pi])
    X = np.array([[1.0, -0.0]])
    V = np.array([[1.0, 0.0]])
    F = f.velocity_batch(X)
    assert np.arctan2(F[0, 0] * V[0, 1] - F[0, 1] * V[0, 0], F[0] @ V[0]) == -math.pi
    m = GPMDS(f)
    assert m.add_points(X, V) == 1
    assert m.targets[0, 0] == math.pi
