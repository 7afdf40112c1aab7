import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.linalg import solve_triangular

from lmds import GPMDS, InvalidInputError, LinearDS, ModelFormatError, rollout
from lmds.metrics import mean_reference_distance

coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False, width=64)


def curved_demo(n=200, turns=1.2):
    """A spiral ending at the origin, with its velocity."""
    t = np.linspace(0.0, 1.0, n)
    r = 1.0 - t
    a = 2 * math.pi * turns * t
    X = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    V = np.gradient(X, t, axis=0) / 4.0
    return X, V


@pytest.fixture(scope="module")
def model2d():
    X, V = curved_demo()
    m = GPMDS(LinearDS(np.zeros(2)))
    m.add_demonstration(X, V)
    return m


def test_kappa_targets_of_known_pairs():
    f = LinearDS(np.zeros(2))
    m = GPMDS(f, noise_var=1e-6, angle_tol=0.0, speed_tol=0.0)
    x = np.array([[0.5, 0.0], [0.0, 0.7]])
    m.add_points(x, 2.0 * f.velocity_batch(x))  # xdot = 2 f: kappa = 1, no rotation
    np.testing.assert_allclose(m.targets[:, 1], [1.0, 1.0])
    np.testing.assert_allclose(m.targets[:, 0], [0.0, 0.0])
    m.clear()
    m.add_points(x, 0.5 * f.velocity_batch(x))
    np.testing.assert_allclose(m.targets[:, 1], [-0.5, -0.5])
    # speed modulation works: at a training point the speed ratio is close to 1 + kappa
    v = m.velocity(x[0])
    assert np.linalg.norm(v) / np.linalg.norm(f.velocity(x[0])) == pytest.approx(0.5, abs=0.02)


def test_3d_has_three_rotation_outputs_and_one_speed_output():
    f = LinearDS(np.zeros(3))
    m = GPMDS(f)
    x = np.array([[0.3, 0.2, 0.0]])  # f(x) in the xy-plane, so the minimal axis is z
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    m.add_points(x, f.velocity_batch(x) @ R.T * 1.5)
    assert m.targets.shape == (1, 4)
    theta = m.targets[0, :3]
    np.testing.assert_allclose(theta / np.linalg.norm(theta), [0, 0, 1], atol=1e-12)
    assert np.linalg.norm(theta) == pytest.approx(math.pi / 2)
    assert m.targets[0, 3] == pytest.approx(0.5)


def test_adversarial_slow_pair_keeps_kappa_above_floor():
    """Two points one lengthscale apart, each asking for 5 % of f's speed."""
    f = LinearDS(np.zeros(2))
    ell = 0.1
    m = GPMDS(f, lengthscale=ell, noise_var=1e-4, kappa_floor=-0.97)
    X = np.array([[0.5, 0.0], [0.5 + ell, 0.0]])
    m.add_points(X, 0.05 * f.velocity_batch(X))
    grid = np.stack([np.linspace(0.3, 0.8, 501), np.zeros(501)], axis=1)
    # the plain GP mean of kappa overshoots below -1 between/around the points
    raw = m._gp.kernel_matrix(grid, m.X) @ m._gp.alpha
    assert raw[:, 1].min() < -1.0
    _, kappa = m.parameters_batch(grid)
    assert kappa.min() > -0.97
    assert all(m.parameters(x).kappa > -0.97 for x in grid[::10])
    speeds = np.linalg.norm(m.velocity_batch(grid), axis=1)
    assert (speeds > 0).all()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    arrays(float, (6, 2), elements=coord),
    arrays(float, (6, 2), elements=st.floats(-50, 50, allow_nan=False, width=64)),
    st.sampled_from([1e-6, 1e-2, 0.1]),
)
@example(np.zeros((6, 2)), np.ones((6, 2)), 0.1)  # every pair at x*: none is kept
@example(  # six pairs at one x asking for opposite velocities, with the smallest noise
    np.tile([1.0, 0.0], (6, 1)), np.array([[0.0, 50.0], [0.0, -50.0]] * 3), 1e-6
)
@example(  # 0.1 % of f's speed: kappa asked for -0.999, held above the floor
    np.array([[0.1 * k, 0.0] for k in range(1, 7)]),
    np.array([[-1e-4 * k, 0.0] for k in range(1, 7)]),
    1e-6,
)
@example(  # against f(x) = -x everywhere: theta asked for pi
    np.array([[0.2 * k, -0.1 * k] for k in range(1, 7)]), np.array([[0.2, -0.1]] * 6), 1e-6
)
@example(  # the corners of the drawn range, with the largest speeds
    np.array([[2.0, 2.0], [-2.0, 2.0], [2.0, -2.0], [-2.0, -2.0], [2.0, 0.0], [0.0, -2.0]]),
    np.full((6, 2), -50.0),
    0.1,
)
def test_guarantees_hold_for_arbitrary_data(X, V, noise):
    f = LinearDS(np.zeros(2))
    m = GPMDS(f, noise_var=noise, angle_tol=0.0, speed_tol=0.0)
    m.add_demonstration(X, V)
    rng = np.random.default_rng(0)
    Q = np.concatenate([rng.uniform(-3, 3, size=(300, 2)), X + 1e-3])
    theta, kappa = m.parameters_batch(Q)
    assert np.isfinite(theta).all() and np.isfinite(kappa).all()
    assert kappa.min() >= m.hyperparameters.kappa_floor  # > -1: M has full rank
    G, F = m.velocity_batch(Q), f.velocity_batch(Q)
    ratio = np.linalg.norm(G, axis=1) / np.linalg.norm(F, axis=1)
    assert ratio.min() >= (1 + m.hyperparameters.kappa_floor) * (1 - 1e-12)  # no zero of g but x*
    # exact locality and exact identity at the attractor
    if m.n_points == 0:
        np.testing.assert_array_equal(G, F)
        return
    far = Q[np.min(np.linalg.norm(Q[:, None] - m.X[None], axis=2), axis=1) >= m.locality_radius]
    for q in far[:20]:
        np.testing.assert_array_equal(m.modulation(q), np.eye(2))
    near = rng.normal(size=(20, 2))
    near *= (m.identity_radius * rng.uniform(0, 1, 20) / np.linalg.norm(near, axis=1))[:, None]
    for q in near:
        np.testing.assert_array_equal(m.modulation(q), np.eye(2))


def test_no_zero_of_g_away_from_the_attractor_on_a_dense_grid(model2d):
    g = np.linspace(-1.5, 1.5, 301)
    Q = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    Q = Q[np.linalg.norm(Q, axis=1) > 1e-9]
    speed = np.linalg.norm(model2d.velocity_batch(Q), axis=1)
    fspeed = np.linalg.norm(Q, axis=1)
    assert (speed / fspeed).min() > 1 + model2d.hyperparameters.kappa_floor


def test_exact_locality_radius(model2d):
    c = model2d.locality_radius
    assert c == pytest.approx(math.sqrt(20) * model2d.hyperparameters.lengthscale)
    rng = np.random.default_rng(3)
    Q = rng.uniform(-3, 3, size=(4000, 2))
    dmin = np.min(np.linalg.norm(Q[:, None] - model2d.X[None], axis=2), axis=1)
    outside = Q[dmin >= c]
    inside = Q[dmin < 0.5 * c]
    assert len(outside) > 100
    for q in outside[:200]:
        np.testing.assert_array_equal(model2d.modulation(q), np.eye(2))
        np.testing.assert_array_equal(model2d.velocity(q), -q)
    # inside the data the modulation is not the identity
    assert any(not np.allclose(model2d.modulation(q), np.eye(2)) for q in inside[:50])


def test_identity_near_the_attractor_and_dropped_points():
    f = LinearDS(np.array([0.2, -0.1]))
    m = GPMDS(f, min_attractor_distance=0.05)
    assert m.identity_radius == pytest.approx(0.025)
    # points inside r0, at the attractor, or with f == 0 are dropped without poisoning
    X = np.array([[0.2, -0.1], [0.21, -0.1], [0.3, 0.0], [0.35, 0.05]])
    V = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 0.0], [0.3, -0.2]])
    kept = m.add_demonstration(X, V)
    assert kept == 1 and m.n_points == 1
    np.testing.assert_array_equal(m.X[0], X[3])
    for r in (0.0, 0.01, 0.0249):
        x = f.attractor + r * np.array([0.6, 0.8])
        np.testing.assert_array_equal(m.modulation(x), np.eye(2))
    assert np.isfinite(m.velocity_batch(np.random.default_rng(0).normal(size=(50, 2)))).all()


def test_anti_parallel_demonstrations_give_a_finite_model():
    f = LinearDS(np.zeros(3))
    X = np.array([[0.5, 0.0, 0.0], [0.6, 0.0, 0.0], [0.7, 0.0, 0.0]])
    m = GPMDS(f)
    m.add_demonstration(X, -f.velocity_batch(X))  # exactly against f
    assert m.n_points >= 1
    np.testing.assert_allclose(np.linalg.norm(m.targets[:, :3], axis=1), math.pi)
    V = m.velocity_batch(np.random.default_rng(1).normal(scale=0.5, size=(100, 3)))
    assert np.isfinite(V).all()
    m2 = GPMDS(LinearDS(np.zeros(2)))
    m2.add_demonstration(X[:, :2], -X[:, :2] * -1.0)
    assert np.isfinite(m2.velocity([0.6, 0.0])).all()


@pytest.mark.parametrize(
    "X, V",
    [
        (np.zeros((3, 3)), np.zeros((3, 3))),
        (np.zeros((3, 2)), np.zeros((2, 2))),
        (np.array([[np.nan, 0.0]]), np.ones((1, 2))),
        (np.ones((1, 2)), np.array([[np.inf, 0.0]])),
    ],
)
def test_bad_training_input(X, V):
    m = GPMDS(LinearDS(np.zeros(2)))
    with pytest.raises(InvalidInputError):
        m.add_demonstration(X, V)
    assert m.n_points == 0


def test_unwrap_takes_end_start_or_none():
    """The argument check (on LASA data, why "end": test_lasa_benchmark, -m slow)."""
    X, V = curved_demo(60)
    for mode in ("end", "start", "none"):
        assert GPMDS(LinearDS(np.zeros(2))).add_demonstration(X, V, unwrap=mode) > 0
    m = GPMDS(LinearDS(np.zeros(2)))
    with pytest.raises(InvalidInputError, match="unwrap"):
        m.add_demonstration(X, V, unwrap="sideways")
    assert m.n_points == 0


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [1.0, 2.0, 3.0], 1.0])
def test_bad_query_input(model2d, bad):
    for fn in (model2d.velocity, model2d.modulation, model2d.parameters):
        with pytest.raises(InvalidInputError):
            fn(bad)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"lengthscale": 0.0},
        {"noise_var": -1.0},
        {"kappa_floor": -1.0},
        {"kappa_floor": 0.1},
        {"identity_radius": 0.1, "min_attractor_distance": 0.05},
    ],
)
def test_bad_hyperparameters(kwargs):
    with pytest.raises(InvalidInputError):
        GPMDS(LinearDS(np.zeros(2)), **kwargs)


def naive_selection(model, X, V):
    """One-at-a-time selection with a full solve per candidate (the reference)."""
    idx, Y = model._shape.targets(X, V, unwrap="end")
    hp = model.hyperparameters
    keep_X, keep_Y = [], []
    for j, i in enumerate(idx):
        if keep_X:
            A = np.array(keep_X)
            K = model._gp.kernel_matrix(A, A) + hp.noise_var * np.eye(len(A))
            pred = model._gp.kernel_matrix(X[i : i + 1], A)[0] @ np.linalg.solve(
                K, np.array(keep_Y)
            )
            kappa = model._shape.floor_array(pred[1:])[0]  # the kappa the model would serve
            if abs(pred[0] - Y[j, 0]) <= hp.angle_tol and abs(kappa - Y[j, 1]) <= hp.speed_tol:
                continue
        keep_X.append(X[i])
        keep_Y.append(Y[j])
    return np.array(keep_X), np.array(keep_Y)


def test_incremental_selection_equals_the_one_at_a_time_reference():
    X, V = curved_demo(300)
    m = GPMDS(LinearDS(np.zeros(2)))
    kept = m.add_demonstration(X, V)
    ref_X, ref_Y = naive_selection(m.__class__(LinearDS(np.zeros(2))), X, V)
    assert kept == len(ref_X) and 10 < kept < 300
    np.testing.assert_array_equal(m.X, ref_X)
    np.testing.assert_allclose(m.targets, ref_Y)
    # the weights equal a direct solve of the full system
    K = m._gp.kernel_matrix(m.X, m.X) + m.hyperparameters.noise_var * np.eye(kept)
    np.testing.assert_allclose(m._gp.alpha, np.linalg.solve(K, m.targets), rtol=1e-8, atol=1e-10)


def test_second_demonstration_uses_the_first():
    X, V = curved_demo(200)
    m = GPMDS(LinearDS(np.zeros(2)))
    n1 = m.add_demonstration(X, V)
    n2 = m.add_demonstration(X, V)  # the same motion again adds (almost) nothing
    assert n1 > 10 and n2 < 0.1 * n1
    L = m._gp.L[: m.n_points, : m.n_points]
    K = m._gp.kernel_matrix(m.X, m.X) + m.hyperparameters.noise_var * np.eye(m.n_points)
    np.testing.assert_allclose(L @ L.T, K, atol=1e-10)
    z = solve_triangular(L, m.targets, lower=True)
    np.testing.assert_allclose(m._gp.z[: m.n_points], z, atol=1e-10)


def test_changing_hyperparameters_refits_consistently():
    X, V = curved_demo(100)
    m = GPMDS(LinearDS(np.zeros(2)), lengthscale=0.1)
    m.add_points(X, V)
    q = np.array([0.3, 0.2])
    before = m.velocity(q)
    m.set_hyperparameters(lengthscale=0.2, noise_var=0.05)
    fresh = GPMDS(LinearDS(np.zeros(2)), lengthscale=0.2, noise_var=0.05)
    fresh.add_points(X, V)
    np.testing.assert_allclose(m.velocity(q), fresh.velocity(q), atol=1e-10)
    assert not np.allclose(m.velocity(q), before)
    assert m.locality_radius == pytest.approx(fresh.locality_radius)


def test_queries_do_not_mutate(model2d):
    state = [
        a.copy()
        for a in (model2d._gp.X, model2d._gp.Y, model2d._gp.L, model2d._gp.z, model2d._gp.alpha)
    ]
    rng = np.random.default_rng(5)
    for q in rng.normal(size=(20, 2)):
        model2d.velocity(q)
        model2d.modulation(q)
        model2d.parameters(q)
    model2d.velocity_batch(rng.normal(size=(2000, 2)))
    after = (model2d._gp.X, model2d._gp.Y, model2d._gp.L, model2d._gp.z, model2d._gp.alpha)
    for a, b in zip(state, after, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError):
        model2d.X[0, 0] = 1.0  # the exposed arrays are read-only copies


def test_single_and_batch_queries_agree(model2d):
    rng = np.random.default_rng(2)
    Q = rng.uniform(-1.2, 1.2, size=(300, 2))
    Vb = model2d.velocity_batch(Q)
    th, ka = model2d.parameters_batch(Q)
    for i in range(0, 300, 7):
        np.testing.assert_allclose(model2d.velocity(Q[i]), Vb[i], atol=1e-12)
        M = model2d.modulation(Q[i])
        np.testing.assert_allclose(M @ model2d.original.velocity(Q[i]), Vb[i], atol=1e-12)
        p = model2d.parameters(Q[i])
        assert p.kappa == pytest.approx(ka[i], abs=1e-12)
        np.testing.assert_allclose(p.theta, th[i], atol=1e-12)


@pytest.mark.parametrize("dim", [3, 4])
def test_higher_dimensions_single_and_batch_agree(dim):
    rng = np.random.default_rng(dim)
    f = LinearDS(np.zeros(dim), max_speed=0.8)
    X = rng.normal(scale=0.5, size=(40, dim))
    V = rng.normal(size=(40, dim))
    m = GPMDS(f, lengthscale=0.3)
    m.add_demonstration(X, V)
    Q = rng.normal(scale=0.5, size=(30, dim))
    Vb = m.velocity_batch(Q)
    for i in range(30):
        np.testing.assert_allclose(m.velocity(Q[i]), Vb[i], atol=1e-10)
        M = m.modulation(Q[i])
        s = np.linalg.svd(M, compute_uv=False)
        np.testing.assert_allclose(s, s[0])  # a scaled rotation
        assert s[0] > 1 + m.hyperparameters.kappa_floor


def test_a_demonstration_is_reproduced_closely():
    X, V = curved_demo(300)
    m = GPMDS(LinearDS(np.zeros(2)), noise_var=0.01)
    m.add_demonstration(X, V)
    res = rollout(m, X[0] + [0.005, 0.0])
    assert res.success
    assert mean_reference_distance(res.path, X) < 0.01
    plain = rollout(LinearDS(np.zeros(2)), X[0])
    assert mean_reference_distance(plain.path, X) > 0.1  # the task needed the modulation


def test_save_load_round_trip_is_bit_exact(tmp_path, model2d):
    path = tmp_path / "model.npz"
    model2d.save(path)
    loaded = GPMDS.load(path)
    assert loaded.hyperparameters == model2d.hyperparameters
    Q = np.random.default_rng(0).uniform(-1, 1, size=(500, 2))
    np.testing.assert_array_equal(loaded.velocity_batch(Q), model2d.velocity_batch(Q))
    np.testing.assert_array_equal(loaded.velocity(Q[3]), model2d.velocity(Q[3]))
    X, V = curved_demo(50, turns=0.5)
    a, b = GPMDS.load(path), GPMDS.load(path)
    model_copy_kept = a.add_demonstration(X * 0.7, V)
    assert b.add_demonstration(X * 0.7, V) == model_copy_kept
    np.testing.assert_array_equal(a.velocity_batch(Q), b.velocity_batch(Q))
    assert list(tmp_path.iterdir()) == [path]  # no temporary left behind


def test_load_rejects_bad_files(tmp_path, model2d):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a model")
    with pytest.raises(ModelFormatError):
        GPMDS.load(bad)
    import json

    path = tmp_path / "m.npz"
    model2d.save(path)
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["meta"]))
    meta["version"] = 99
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "v99.npz", **arrays)
    with pytest.raises(ModelFormatError, match="version 99"):
        GPMDS.load(tmp_path / "v99.npz")
    arrays["meta"] = np.array(json.dumps({**meta, "version": 1}))
    arrays["L"] = arrays["L"][:-1]
    np.savez(tmp_path / "short.npz", **arrays)
    with pytest.raises(ModelFormatError, match="shape"):
        GPMDS.load(tmp_path / "short.npz")


def test_determinism():
    X, V = curved_demo(200)
    a, b = GPMDS(LinearDS(np.zeros(2))), GPMDS(LinearDS(np.zeros(2)))
    a.add_demonstration(X, V)
    b.add_demonstration(X, V)
    np.testing.assert_array_equal(a._gp.alpha, b._gp.alpha)
