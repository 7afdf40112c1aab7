"""The edges of the GP-MDS guarantees (issue 16), in both query paths."""

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from lmds import GPMDS, InvalidInputError, LinearDS, rollout
from lmds._validation import as_point
from lmds.dynamics import LimitCycleDS, ds_from_dict
from lmds.rollout import RolloutStatus


def spiral(n=120, radius=1.0, turns=1.2, centre=(0.0, 0.0)):
    t = np.linspace(0.0, 1.0, n)
    r = radius * (1.0 - t)
    a = 2 * math.pi * turns * t
    X = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    V = np.gradient(X, t, axis=0) / 4.0
    return X + np.asarray(centre), V


def both_paths(m, x):
    """(M, g, theta, kappa) from the single-point path and from the batch path."""
    theta_b, kappa_b = m.parameters_batch(x[None])
    single = (m.modulation(x), m.velocity(x), m.parameters(x).theta, m.parameters(x).kappa)
    batch = (None, m.velocity_batch(x[None])[0], theta_b[0], kappa_b[0])
    return single, batch


# ---------------------------------------------------------------- 1. identity radius
def test_identity_radius_equal_to_min_attractor_distance_is_refused():
    # issue 16 item 1: at x = (0.05, 0) the two paths disagreed (M = I vs a full modulation)
    with pytest.raises(InvalidInputError, match=r"identity_radius must be in \[0, "):
        GPMDS(LinearDS(np.zeros(2)), min_attractor_distance=0.05, identity_radius=0.05)
    with pytest.raises(InvalidInputError, match="must be 0 when min_attractor_distance is 0"):
        GPMDS(LinearDS(np.zeros(2)), min_attractor_distance=0.0, identity_radius=0.01)


def test_zero_min_attractor_distance_gives_identity_at_the_attractor_in_both_paths():
    f = LinearDS(np.zeros(2))
    m = GPMDS(f, min_attractor_distance=0.0, lengthscale=0.2)
    assert m.identity_radius == 0.0
    X = np.array([[0.02, 0.0], [0.0, 0.03], [-0.02, -0.01]])
    V = 1.5 * (X @ np.array([[0.0, -1.0], [1.0, 0.0]]))  # rotated and faster
    assert m.add_points(X, V) == 3
    x_star = np.zeros(2)
    np.testing.assert_array_equal(m.modulation(x_star), np.eye(2))
    assert m.parameters(x_star).kappa == 0.0
    theta, kappa = m.parameters_batch(x_star[None])
    assert theta[0, 0] == 0.0 and kappa[0] == 0.0
    # right next to x* the modulation is on (r0 = 0: no protection), the same in both paths
    q = np.array([1e-3, 0.0])
    th, _ = m.parameters_batch(q[None])
    assert abs(th[0, 0]) > 0.5
    assert m.parameters(q).theta[0] == pytest.approx(th[0, 0], rel=1e-12)
    np.testing.assert_allclose(m.velocity(q), m.velocity_batch(q[None])[0], rtol=1e-12)
    # g stays continuous at x* (f(x*) = 0): no jump in the velocity
    assert np.linalg.norm(m.velocity(np.array([1e-9, 0.0]))) < 1e-8


@pytest.mark.parametrize("r0, r_id", [(0.05, 0.025), (0.05, 0.0), (0.05, 0.04999999999999999)])
def test_radial_factor_at_its_exact_edges_agrees_in_both_paths(r0, r_id):
    f = LinearDS(np.zeros(2))
    m = GPMDS(f, min_attractor_distance=r0, identity_radius=r_id, lengthscale=0.2)
    X = np.array([[0.06, 0.0], [0.0, 0.07], [-0.08, 0.0]])
    m.add_points(X, 2.0 * (X @ np.array([[0.0, -1.0], [1.0, 0.0]])))
    for dist in (r_id, r0, 0.5 * (r_id + r0), np.nextafter(r0, 0.0), np.nextafter(r_id, 1.0)):
        x = np.array([dist, 0.0])
        (M, g, th, ka), (_, gb, thb, kab) = both_paths(m, x)
        assert th[0] == thb[0] and ka == kab, dist  # the same radial factor in both paths
        np.testing.assert_allclose(g, gb, rtol=1e-14, atol=0)
        if dist <= r_id:
            np.testing.assert_array_equal(M, np.eye(2))
            np.testing.assert_array_equal(gb, f.velocity(x))
        elif dist >= 0.5 * (r_id + r0):
            assert ka != 0.0


# ---------------------------------------------------------------- 2. large coordinates
def exact_dist2(a, b):
    return sum((Fraction(float(u)) - Fraction(float(v))) ** 2 for u, v in zip(a, b, strict=True))


def points_just_outside(model, rng, n_try=300):
    """Points whose exact distance to the nearest input is c to within a few ulp."""
    c = model.locality_radius
    c2 = Fraction(c) ** 2
    X = model.X
    ulp = float(np.spacing(np.abs(X).max()))
    window = (Fraction(c) + Fraction(4 * ulp + 1e-13 * c)) ** 2
    out = []
    mean = X.mean(axis=0)
    for _ in range(n_try):
        xi = X[rng.integers(len(X))]
        u = (xi - mean) / np.linalg.norm(xi - mean) + 0.5 * rng.normal(size=X.shape[1])
        u /= np.linalg.norm(u)
        q = xi + c * u
        for _ in range(200):  # step outwards by ulps until the exact distance is >= c
            if exact_dist2(q, xi) >= c2:
                break
            q = np.nextafter(q, q + u)
        d2 = [exact_dist2(q, xj) for xj in X]
        if c2 <= min(d2) <= window:
            out.append(q)
    return np.array(out)


@pytest.mark.parametrize("scale", [10.0, 1e3, 1e6, 1e12])
def test_identity_exactly_at_the_locality_radius_at_large_coordinates(scale):
    centre = np.array([scale, -0.7 * scale])
    f = LinearDS(centre)
    m = GPMDS(f, lengthscale=0.15)
    X, V = spiral(centre=centre, radius=2.0)
    assert m.add_demonstration(X, V) > 5
    Q = points_just_outside(m, np.random.default_rng(1))
    assert len(Q) >= 20
    for q in Q:
        np.testing.assert_array_equal(m.modulation(q), np.eye(2))
        np.testing.assert_array_equal(m.velocity(q), f.velocity(q))
    np.testing.assert_array_equal(m.velocity_batch(Q), f.velocity_batch(Q))
    theta, kappa = m.parameters_batch(Q)
    assert not theta.any() and not kappa.any()


@pytest.mark.parametrize("offset", [1e3, 1e6, 3e6])
def test_model_far_from_the_origin_equals_the_model_at_the_origin(offset):
    # the same data shifted: the modulation must not depend on where the origin is
    o = np.array([offset, 2.0 * offset])
    X, V = spiral(200, radius=2.0)
    a, b = GPMDS(LinearDS(np.zeros(2))), GPMDS(LinearDS(o))
    assert a.add_points(X, V) == b.add_points(X + o, V)  # add_points: no selection
    assert np.isfinite(b._gp.alpha).all()
    Q = np.random.default_rng(2).uniform(-2, 2, size=(300, 2))
    ulp = np.spacing(offset) * 4  # the shifted query points are rounded to this
    np.testing.assert_allclose(b.velocity_batch(Q + o), a.velocity_batch(Q), atol=2e3 * ulp)
    far = o + np.array([50.0, 0.0])  # 50 units from any data
    np.testing.assert_array_equal(b.velocity(far), b.original.velocity(far))
    assert np.isfinite(b.velocity_batch(Q + o)).all()


# ---------------------------------------------------------------- 3. 3-D limit cycle
def test_3d_limit_cycle_original_saves_and_loads_bit_exact(tmp_path):
    normal = np.array([0.0, 0.7071067811865475, 0.7071067811865475])
    f = LimitCycleDS(np.zeros(3), 0.5, 1.0, normal=normal)
    np.testing.assert_array_equal(f.normal, normal)  # kept as given: already unit
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, size=(60, 3))
    m = GPMDS(f, lengthscale=0.3)
    m.add_points(X, 1.3 * f.velocity_batch(X) + 0.1 * rng.normal(size=X.shape))
    m.save(tmp_path / "m.npz")
    loaded = GPMDS.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(loaded.original.normal, normal)
    Q = rng.uniform(-1, 1, size=(2000, 3))
    np.testing.assert_array_equal(loaded.velocity_batch(Q), m.velocity_batch(Q))
    np.testing.assert_array_equal(loaded.velocity(Q[7]), m.velocity(Q[7]))


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(
    st.tuples(finite, finite, finite).filter(lambda n: any(n)),
    st.integers(-150, 150),
)
@example((0.0, 0.0, 1.0), 0)  # the default normal
@example((1e6, -1e6, 1e6), 150)  # 1.7e156: its squared norm overflows
@example((1e-6, 1e-6, -1e-6), -150)  # 1.7e-156: its squared norm underflows
@example((5e-324, 0.0, 0.0), 0)  # the smallest subnormal
@example((1.0, 0.0, 0.0), 150)  # on an axis, the largest scale
@example((3.0, 4.0, 0.0), -150)  # on an axis pair, the smallest scale
def test_limit_cycle_normal_round_trips_through_to_dict(n, exponent):
    n = np.array(n) * 10.0**exponent
    if not np.any(n) or not np.isfinite(n).all():
        return
    f = LimitCycleDS(np.array([0.1, 0.2, 0.3]), 0.5, -2.0, normal=n)
    g = ds_from_dict(f.to_dict())
    assert g.to_dict() == f.to_dict()
    np.testing.assert_array_equal(g.normal, f.normal)
    assert abs(np.linalg.norm(f.normal) - 1.0) < 1e-15
    X = np.random.default_rng(0).uniform(-1, 1, size=(20, 3))
    np.testing.assert_array_equal(g.velocity_batch(X), f.velocity_batch(X))


# ---------------------------------------------------------------- 4. selection on floored kappa
def test_selection_decides_on_the_floored_kappa_the_model_predicts():
    f = LinearDS(np.zeros(2))
    X = np.array([[1.0, 0.0], [0.9, 0.0], [0.95, 0.0]])
    K = np.array([-0.9, -0.9, -0.7])
    V = (1.0 + K)[:, None] * f.velocity_batch(X)  # no rotation: theta targets are 0
    m = GPMDS(f, lengthscale=0.1, noise_var=1e-4)
    assert m.add_demonstration(X, V) == 2  # the third pair is not kept
    np.testing.assert_array_equal(m.X, X[:2])
    raw = m._gp.mean(X[2])[1]
    assert raw == pytest.approx(-0.9602, abs=1e-4)  # raw error 0.26 > speed_tol
    kappa = m.parameters(X[2]).kappa
    assert kappa == pytest.approx(-0.8798, abs=1e-4)  # what the model serves: error 0.18
    assert abs(kappa - K[2]) <= m.hyperparameters.speed_tol
    assert m.parameters_batch(X[2:])[1][0] == pytest.approx(kappa, rel=1e-14)


# ---------------------------------------------------------------- 5. the floor map
@pytest.mark.parametrize("floor", [-0.9, -0.5, -0.1, -0.02])
def test_floor_reached_exactly_about_35_band_widths_below(floor):
    m = GPMDS(LinearDS(np.zeros(2)), kappa_floor=floor)
    band = min(0.1, -floor / 2)
    lo = floor + band
    k = m._shape.floor_array(np.array([lo, lo + 1e-3, lo - 1e-9, lo - 30 * band, lo - 40 * band]))
    assert k[0] == lo and k[1] == lo + 1e-3  # the identity above floor + band
    assert floor < k[2] < lo - 1e-9 + 1e-15  # bends just below
    assert k[3] > floor  # 30 band widths below: still strictly above the floor
    assert k[4] == floor  # 40 band widths below: exactly the floor
    # the crossing: where band * exp(-w) drops under half an ulp of the floor
    half_ulp = (abs(floor) - np.nextafter(abs(floor), 0.0)) / 2
    w = math.log(band / half_ulp)
    assert 33 < w < 37
    k = m._shape.floor_array(np.array([lo - (w - 0.5) * band, lo - (w + 0.5) * band]))
    assert k[0] > floor and k[1] == floor


# ---------------------------------------------------------------- 6. untested paths
def test_velocity_batch_with_max_speed_caps_and_keeps_the_direction():
    X, V = spiral(150)
    free = GPMDS(LinearDS(np.zeros(2)))
    capped = GPMDS(LinearDS(np.zeros(2)), max_speed=1.2)
    free.add_demonstration(X, V)
    capped.add_demonstration(X, V)
    Q = np.random.default_rng(4).uniform(-1.5, 1.5, size=(400, 2))
    vf, vc = free.velocity_batch(Q), capped.velocity_batch(Q)
    nf, nc = np.linalg.norm(vf, axis=1), np.linalg.norm(vc, axis=1)
    assert (nf > 1.2).sum() > 50 and (nf < 1.2).sum() > 50
    assert nc.max() <= 1.2 * (1 + 1e-12)
    np.testing.assert_allclose(nc, np.minimum(nf, 1.2), rtol=1e-12)
    np.testing.assert_allclose(vc * nf[:, None], vf * nc[:, None], atol=1e-12)
    for i in range(0, 400, 37):
        np.testing.assert_allclose(capped.velocity(Q[i]), vc[i], rtol=1e-12, atol=1e-15)


def test_speed_tol_none_selects_on_the_rotation_only():
    f = LinearDS(np.zeros(2))
    X = np.stack([np.linspace(1.0, 0.3, 40), np.zeros(40)], axis=1)
    fast = 3.0 * f.velocity_batch(X)  # right direction, kappa target 2
    rot_only = GPMDS(f, speed_tol=None)
    assert rot_only.hyperparameters.speed_tol is None
    assert rot_only.add_demonstration(X, fast) == 1  # the first pair only
    both = GPMDS(f)
    assert both.add_demonstration(X, fast) > 1


def test_set_hyperparameters_changes_the_selection_thresholds():
    X, V = spiral(200)
    base = GPMDS(LinearDS(np.zeros(2)))
    n_default = base.add_demonstration(X, V)
    loose = GPMDS(LinearDS(np.zeros(2)))
    loose.set_hyperparameters(angle_tol=0.5, speed_tol=1.0)
    hp = loose.hyperparameters
    assert (hp.angle_tol, hp.speed_tol) == (0.5, 1.0)
    assert loose.add_demonstration(X, V) < n_default
    tight = GPMDS(LinearDS(np.zeros(2)))
    tight.set_hyperparameters(angle_tol=0.01, speed_tol=0.02)
    assert tight.add_demonstration(X, V) > n_default
    with pytest.raises(InvalidInputError, match="angle_tol"):
        tight.set_hyperparameters(angle_tol=-0.1)
    with pytest.raises(InvalidInputError, match="speed_tol"):
        tight.set_hyperparameters(speed_tol=float("nan"))
    assert tight.hyperparameters.angle_tol == 0.01  # unchanged after a refusal


class _Field:
    """A velocity field for rollout tests."""

    def __init__(self, fn, dim=2):
        self.dim, self.attractor, self._fn = dim, np.zeros(dim), fn

    def velocity(self, x):
        return self._fn(x)


def _check_failed_prefix(res, x0):
    assert res.status is RolloutStatus.FAILED and not res.success
    np.testing.assert_array_equal(res.path[0], x0)
    assert np.isfinite(res.path).all() and len(res.times) == len(res.path)
    assert (np.diff(res.times) > 0).all()
    assert res.final_distance == pytest.approx(np.linalg.norm(res.path[-1]))


def test_rollout_fails_on_a_non_finite_velocity_and_keeps_the_accepted_steps():
    x0 = np.array([1.0, 0.0])

    def fn(x):  # a rotation, NaN once the path crosses x = 0
        return np.array([-x[1], x[0]]) if x[0] > 0 else np.array([np.nan, 0.0])

    res = rollout(_Field(fn), x0, max_step=0.05)
    _check_failed_prefix(res, x0)
    assert len(res.path) > 10  # not only x0: the steps before the failure
    assert res.path[:, 0].min() > 0  # every state kept was one the field accepted


def test_rollout_fails_on_a_non_finite_path():
    x0 = np.array([1.0, 1.0])

    def fn(x):  # finite velocities whose steps overflow the state; refuses non-finite x
        return 1e300 * as_point(x, 2)

    with np.errstate(over="ignore", invalid="ignore"):
        res = rollout(_Field(fn), x0, max_step=1.0, escape_radius=1e308)
    _check_failed_prefix(res, x0)
    assert len(res.path) > 10 and res.n_evaluations < 20_000


def test_rollout_fails_on_a_solver_failure():
    x0 = np.array([0.5, 0.0])
    # xdot = x^2 blows up at t = 2: the step size collapses (solve_ivp status -1)
    with np.errstate(over="ignore"):
        res = rollout(_Field(lambda x: np.array([x[0] ** 2, 0.0])), x0, escape_radius=1e300)
    _check_failed_prefix(res, x0)
    assert res.n_evaluations < 20_000  # not the evaluation budget
    assert res.times[-1] < 2.01 and res.path[-1, 0] > 1e6


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([10.0, 1e3, 1e6]))
@example(0, 10.0)
@example(0, 1e6)  # the largest scale: an ulp of the centre is 1e-10
@example(2**32 - 1, 1e3)
def test_locality_at_random_scales(seed, scale):
    rng = np.random.default_rng(seed)
    centre = scale * rng.uniform(-1, 1, size=2)
    m = GPMDS(LinearDS(centre), lengthscale=0.15)
    X = centre + rng.uniform(-2, 2, size=(8, 2))
    m.add_points(X, rng.normal(size=(8, 2)))
    Q = points_just_outside(m, rng, n_try=20)
    if len(Q):
        np.testing.assert_array_equal(m.velocity_batch(Q), m.original.velocity_batch(Q))
        for q in Q:
            np.testing.assert_array_equal(m.modulation(q), np.eye(2))
