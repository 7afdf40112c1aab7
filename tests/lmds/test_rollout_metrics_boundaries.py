"""Rollout statuses, metrics and rotations at their boundaries (see docs/testing.md)."""

import math

import numpy as np
import pytest

from lmds import InvalidInputError, LinearDS, RolloutStatus, metrics, rollout, rotations


class Field:
    """A hand-made field."""

    def __init__(self, fn, dim=2, attractor=None):
        self.fn, self.dim = fn, dim
        self.attractor = np.zeros(dim) if attractor is None else np.asarray(attractor)
        self.calls = 0

    def velocity(self, x):
        self.calls += 1
        return self.fn(x)


# ---------------------------------------------------------------- rollout


def test_solver_failure_is_integration_failed():
    # xdot = x^2 from 1 blows up at t = 1: the step size collapses (solve_ivp status -1)
    f = Field(lambda x: x * x, dim=1, attractor=[-1.0])
    res = rollout(f, np.array([1.0]), escape_radius=1e300, max_evaluations=10**6)
    assert res.status is RolloutStatus.FAILED and not res.success
    assert np.isfinite(res.path).all() and res.path[0, 0] == 1.0
    assert len(res.path) == len(res.times) > 2
    assert res.final_distance == pytest.approx(abs(res.path[-1, 0] + 1.0))


def test_start_within_target_radius_succeeds_at_once():
    ds = Field(lambda x: -x)
    res = rollout(ds, np.array([0.0099, 0.0]), target_radius=0.01)
    assert res.status is RolloutStatus.TARGET and res.n_evaluations == 0 and ds.calls == 0
    np.testing.assert_array_equal(res.path, [[0.0099, 0.0]])
    np.testing.assert_array_equal(res.times, [0.0])
    assert res.final_distance == 0.0099
    edge = rollout(ds, np.array([0.0, 0.01]), target_radius=0.01)
    assert edge.n_evaluations == 0 and edge.success
    out = rollout(ds, np.array([0.0101, 0.0]), target_radius=0.01)
    assert out.status is RolloutStatus.TARGET and out.n_evaluations > 0
    assert out.final_distance == pytest.approx(0.01, abs=1e-9)
    assert len(out.path) >= 2 and out.times[-1] == pytest.approx(math.log(1.01), rel=1e-3)


def test_target_and_escape_radii():
    ds = Field(lambda x: -x)
    res = rollout(ds, np.array([1.0, 0.0]), target_radius=0.3)
    assert res.success and res.final_distance == pytest.approx(0.3, abs=1e-9)
    assert res.times[-1] == pytest.approx(math.log(1 / 0.3), rel=1e-4)
    away = rollout(Field(lambda x: x), np.array([1.0, 0.0]), escape_radius=2.0)
    assert away.status is RolloutStatus.ESCAPED
    assert away.final_distance == pytest.approx(2.0, abs=1e-9)
    assert away.times[-1] == pytest.approx(math.log(2.0), rel=1e-4)


def test_horizon_path_holds_every_accepted_step_in_order():
    ds = Field(lambda x: np.array([-x[1], x[0]]))  # a rotation: never reaches the target
    res = rollout(ds, np.array([1.0, 0.0]), horizon=3.0, max_step=0.1)
    assert res.status is RolloutStatus.HORIZON
    assert res.times[0] == 0.0 and res.times[-1] == pytest.approx(3.0)
    assert np.all(np.diff(res.times) > 0) and np.all(np.diff(res.times) <= 0.1 + 1e-12)
    np.testing.assert_allclose(np.linalg.norm(res.path, axis=1), 1.0, atol=1e-5)
    assert res.n_evaluations == ds.calls


def test_budget_and_non_finite_failures_keep_the_accepted_prefix():
    ds = Field(lambda x: np.array([-x[1], x[0]]))
    res = rollout(ds, np.array([1.0, 0.0]), horizon=100.0, max_evaluations=50)
    assert res.status is RolloutStatus.FAILED and res.n_evaluations == 51
    assert len(res.path) == len(res.times) >= 2
    np.testing.assert_array_equal(res.path[0], [1.0, 0.0])
    assert res.final_distance == pytest.approx(np.linalg.norm(res.path[-1]))
    ok = rollout(ds, np.array([1.0, 0.0]), horizon=100.0, max_evaluations=10**5)
    assert ok.status is RolloutStatus.HORIZON
    inf_at = Field(lambda x: -x if x[0] < 2.0 else np.array([np.inf, 0.0]))
    grow = Field(lambda x: np.array([1.0, 0.0]) if x[0] < 2.0 else np.array([np.nan, 0.0]))
    for f in (grow, inf_at):
        r = rollout(f, np.array([1.0, 0.0]), horizon=5.0)
        assert np.isfinite(r.path).all()


def test_rollout_validates_its_settings():
    ds = LinearDS(np.zeros(2))
    for kw in ({"horizon": 0.0}, {"target_radius": -1.0}, {"escape_radius": 0.0}):
        with pytest.raises(InvalidInputError):
            rollout(ds, np.array([1.0, 0.0]), **kw)
    with pytest.raises(InvalidInputError):
        rollout(ds, np.array([1.0, 0.0, 0.0]))


# ---------------------------------------------------------------- metrics


@pytest.mark.parametrize("n", [2, 5, 100, 333])
def test_mean_reference_distance_uses_its_sample_count(n):
    path = np.array([[0.0, 0.0], [1.0, 0.0]])
    reference = np.array([[0.0, 1.0]])
    s = np.linspace(0.0, 1.0, n)
    expected = float(np.mean(np.sqrt(s * s + 1.0)))
    assert metrics.mean_reference_distance(path, reference, n=n) == pytest.approx(
        expected, rel=1e-12
    )


def test_mean_reference_distance_takes_the_nearest_reference_point():
    path = np.array([[0.0, 0.0], [2.0, 0.0]])
    reference = np.array([[0.0, 0.5], [2.0, -0.25], [10.0, 10.0]])
    d = metrics.mean_reference_distance(path, reference, n=3)
    # samples (0,0), (1,0), (2,0): nearest 0.5, min(|(1,-.5)|, |(1,.25)|), 0.25
    assert d == pytest.approx((0.5 + math.hypot(1.0, 0.25) + 0.25) / 3, rel=1e-12)


@pytest.mark.parametrize("offset", [1.0, -1.0])
def test_swept_error_area_is_positive_on_both_sides(offset):
    demo = np.array([[0.0, 0.0], [1.0, 0.0]])
    path = demo + np.array([0.0, offset])
    assert metrics.swept_error_area(path, demo) == pytest.approx(1.0, rel=1e-12)
    assert metrics.swept_error_area(demo, path) == pytest.approx(1.0, rel=1e-12)


def test_swept_error_area_adds_the_regions_of_a_crossing():
    demo = np.array([[0.0, 0.0], [2.0, 0.0]])
    path = np.array([[0.0, 1.0], [1.0, 0.0], [2.0, -1.0]])  # crosses the demo at x = 1
    area = metrics.swept_error_area(path, demo, n=3)
    # with n = 3 the quads are (0,1),(1,0),(1,0),(0,0) and (1,0),(2,-1),(2,0),(1,0)
    assert area == pytest.approx(1.0, rel=1e-12)
    assert metrics.swept_error_area(path, demo, n=101) > 0.9
    with pytest.raises(InvalidInputError):
        metrics.swept_error_area(np.zeros((3, 3)), np.zeros((3, 3)))


def test_resample_by_arc_length_edges():
    p = metrics.resample_by_arc_length(np.array([[0.0, 0.0], [0.0, 0.0], [3.0, 0.0]]), n=4)
    np.testing.assert_allclose(p, [[0, 0], [1, 0], [2, 0], [3, 0]], atol=1e-15)
    still = metrics.resample_by_arc_length(np.array([[1.0, 2.0]]), n=3)
    np.testing.assert_array_equal(still, [[1.0, 2.0]] * 3)
    for bad in (np.zeros((0, 2)), np.zeros(3)):
        with pytest.raises(InvalidInputError):
            metrics.resample_by_arc_length(bad)
    with pytest.raises(InvalidInputError):
        metrics.resample_by_arc_length(np.zeros((3, 2)), n=1)
    two = metrics.resample_by_arc_length(np.array([[0.0, 0.0], [1.0, 1.0]]), n=2)
    np.testing.assert_array_equal(two, [[0.0, 0.0], [1.0, 1.0]])


def test_dtw_velocity_mse_and_final_distance():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = a + np.array([0.0, 0.5])
    assert metrics.dtw_distance(a, b, n=10) == pytest.approx(0.5, rel=1e-12)
    assert metrics.dtw_distance(a, a) == 0.0
    ds = LinearDS(np.zeros(2), gain=1.0)
    X = np.array([[1.0, 0.0], [0.0, 2.0]])
    assert metrics.velocity_mse(ds, X, -X) == 0.0
    assert metrics.velocity_mse(ds, X, np.zeros((2, 2))) == pytest.approx(5.0 / 4.0)
    with pytest.raises(InvalidInputError):
        metrics.velocity_mse(ds, X, np.zeros((3, 2)))
    assert metrics.final_distance(np.array([[9.0, 9.0], [3.0, 4.0]]), [0.0, 0.0]) == 5.0


# ---------------------------------------------------------------- rotations


def test_2d_angle_minus_pi_is_mapped_to_plus_pi():
    # atan2(-0.0, -1) = -pi: the documented result for anti-parallel vectors is +pi
    assert math.atan2(-0.0, -1.0) == -math.pi
    np.testing.assert_array_equal(
        rotations.minimal_rotation(np.array([-1.0, 0.0]), np.array([1.0, 0.0])), [math.pi]
    )
    np.testing.assert_array_equal(
        rotations.minimal_rotation(np.array([1.0, 0.0]), np.array([-1.0, 0.0])), [math.pi]
    )
    assert rotations.wrap_angle(-math.pi) == math.pi
    assert rotations.wrap_angle(3 * math.pi) == math.pi
    assert rotations.wrap_angle(-math.pi + 1e-9) == pytest.approx(-math.pi + 1e-9)


@pytest.mark.parametrize("dim", [2, 3, 4, 5])
def test_minimal_rotation_takes_u_to_v(dim):
    rng = np.random.default_rng(dim)
    for _ in range(10):
        u, v = rng.normal(size=dim), rng.normal(size=dim)
        R = rotations.minimal_rotation_matrix(u, 2.0 * v)
        np.testing.assert_allclose(R @ (u / np.linalg.norm(u)), v / np.linalg.norm(v), atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(dim), atol=1e-12)
        theta = rotations.minimal_rotation(u, v)
        cos = u @ v / np.linalg.norm(u) / np.linalg.norm(v)
        assert np.linalg.norm(theta) == pytest.approx(math.acos(cos), rel=1e-9)
        # rotate_batch agrees with the matrix
        np.testing.assert_allclose(
            rotations.rotate_batch(theta[None], u[None])[0],
            rotations.rotation_matrix(theta, dim) @ u,
            atol=1e-12,
        )


@pytest.mark.parametrize("dim", [3, 4])
def test_minimal_rotation_degenerate_cases(dim):
    u = np.zeros(dim)
    u[0] = 2.0
    p = rotations.num_params(dim)
    np.testing.assert_array_equal(rotations.minimal_rotation(u, 3.0 * u), np.zeros(p))
    np.testing.assert_array_equal(rotations.minimal_rotation(u, np.zeros(dim)), np.zeros(p))
    np.testing.assert_array_equal(rotations.minimal_rotation(np.zeros(dim), u), np.zeros(p))
    anti = rotations.minimal_rotation(u, -u)
    assert np.linalg.norm(anti) == pytest.approx(math.pi)
    R = rotations.rotation_matrix(anti, dim)
    np.testing.assert_allclose(R @ u, -u, atol=1e-12)
    w = rotations.perpendicular(u)
    assert abs(w @ u) < 1e-15 and np.linalg.norm(w) == pytest.approx(1.0)
    g = np.array([3.0, -1.0, 0.5, 2.0])[:dim]  # the least aligned axis is the third
    w = rotations.perpendicular(g)
    e = np.zeros(dim)
    e[2] = 1.0
    h = g / np.linalg.norm(g)
    np.testing.assert_allclose(w, (e - h * h[2]) / np.linalg.norm(e - h * h[2]), rtol=1e-14)
    with pytest.raises(InvalidInputError):
        rotations.minimal_rotation(u, np.full(dim, np.nan))
    with pytest.raises(InvalidInputError):
        rotations.minimal_rotation(u, np.zeros(dim + 1))
    with pytest.raises(InvalidInputError, match="non-zero vector"):
        rotations.perpendicular(np.zeros(dim))


def test_rotation_closed_forms_equal_the_matrix_exponential():
    from scipy.linalg import expm

    rng = np.random.default_rng(7)
    for dim in (2, 3, 4):
        for _ in range(5):
            theta = rng.normal(size=rotations.num_params(dim))
            S = rotations.skew(theta, dim)
            np.testing.assert_array_equal(S, -S.T)
            np.testing.assert_allclose(rotations.unskew(S), theta, rtol=0, atol=0)
            np.testing.assert_allclose(rotations.rotation_matrix(theta, dim), expm(S), atol=1e-12)
    np.testing.assert_array_equal(rotations.rotation_matrix(np.full(3, 1e-13), 3), np.eye(3))
    V = rng.normal(size=(4, 3))
    small = np.zeros((4, 3))
    small[1] = 1e-13
    np.testing.assert_array_equal(rotations.rotate_batch(small, V), V)
    for bad_dim, theta in ((2, np.zeros(2)), (3, np.zeros(2))):
        with pytest.raises(InvalidInputError):
            rotations.rotation_matrix(theta, bad_dim)
    with pytest.raises(InvalidInputError):
        rotations.skew(np.zeros(2), 3)
    with pytest.raises(InvalidInputError):
        rotations.unskew(np.zeros((2, 3)))
    with pytest.raises(InvalidInputError):
        rotations.num_params(1)


def test_unwrap_from_end_is_anchored_at_the_last_angle():
    phi = np.array([3.0, -3.0, 3.1, -3.1])
    out = rotations.unwrap_from_end(phi)
    assert out[-1] == -3.1
    np.testing.assert_allclose(
        np.abs(np.diff(out)), [2 * math.pi - 6.0, 2 * math.pi - 6.1, 2 * math.pi - 6.2], atol=1e-12
    )
    assert np.all(np.abs(np.diff(out)) <= math.pi)
    np.testing.assert_allclose(np.cos(out - phi), 1.0, atol=1e-12)  # multiples of 2 pi
    assert rotations.unwrap_from_end(np.array([])).size == 0
    assert rotations.unwrap_from_end(np.array([5.0]))[0] == pytest.approx(5.0 - 2 * math.pi)


# ---------------------------------------------------------------- settings and messages


def test_rollout_default_limits():
    spin = Field(lambda x: np.array([-(x[1] - 2.0), x[0] - 1.0]), attractor=[1.0, 2.0])
    res = rollout(spin, np.array([2.0, 2.0]))  # a circle round x*: runs to the horizon
    assert res.status is RolloutStatus.HORIZON and res.times[-1] == pytest.approx(60.0)
    assert np.all(np.diff(res.times) <= 0.25 + 1e-12)
    assert res.final_distance == pytest.approx(1.0, abs=1e-4)
    away = rollout(Field(lambda x: x - np.array([1.0, 2.0]), attractor=[1.0, 2.0]), [2.0, 2.0])
    assert away.status is RolloutStatus.ESCAPED
    assert away.final_distance == pytest.approx(8.0, abs=1e-9)
    budget = rollout(spin, np.array([2.0, 2.0]), horizon=1e6)
    assert budget.status is RolloutStatus.FAILED and budget.n_evaluations == 20_001


def test_rollout_with_an_attractor_off_the_origin():
    att = np.array([1.0, 2.0])
    ds = LinearDS(att, gain=1.0)
    near = rollout(ds, att + [0.005, 0.0])
    assert near.n_evaluations == 0 and near.final_distance == pytest.approx(0.005)
    res = rollout(ds, att + [1.0, 0.0], target_radius=0.1)
    assert res.success and res.final_distance == pytest.approx(0.1, abs=1e-9)
    assert res.times[-1] == pytest.approx(math.log(10.0), rel=1e-4)
    bad = rollout(Field(lambda x: np.full(2, np.nan), attractor=att), att + [3.0, 4.0])
    assert bad.status is RolloutStatus.FAILED and bad.final_distance == pytest.approx(5.0)


@pytest.mark.parametrize(
    ("method", "rtol", "atol", "max_step"),
    [("RK23", 1e-3, 1e-4, 0.5), ("DOP853", 1e-9, 1e-12, 0.1)],
)
def test_rollout_passes_its_solver_settings(method, rtol, atol, max_step):
    from scipy.integrate import solve_ivp

    ds = Field(lambda x: np.array([-x[1], x[0]]) - 0.1 * x)
    res = rollout(
        ds,
        np.array([1.0, 0.0]),
        horizon=5.0,
        method=method,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
    )
    ref = solve_ivp(
        lambda t, x: np.array([-x[1], x[0]]) - 0.1 * x,
        (0.0, 5.0),
        np.array([1.0, 0.0]),
        method=method,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
    )
    np.testing.assert_array_equal(res.times, ref.t)
    np.testing.assert_array_equal(res.path, ref.y.T)
    assert res.n_evaluations == ref.nfev


def test_messages_name_the_bad_argument():
    ds = LinearDS(np.zeros(2))
    for kw, name in (
        ({"horizon": 0.0}, "horizon"),
        ({"target_radius": 0.0}, "target_radius"),
        ({"escape_radius": -1.0}, "escape_radius"),
    ):
        with pytest.raises(InvalidInputError, match=rf"\b{name}\b"):
            rollout(ds, np.array([1.0, 0.0]), **kw)
    with pytest.raises(InvalidInputError, match=r"\bx0\b"):
        rollout(ds, np.array([1.0, 0.0, 0.0]))
    with pytest.raises(InvalidInputError, match=r"\breference\b"):
        metrics.mean_reference_distance(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match=r"path must have shape \(K, d\)"):
        metrics.resample_by_arc_length(np.zeros((0, 2)))
    with pytest.raises(InvalidInputError, match="n must be >= 2, got 1"):
        metrics.resample_by_arc_length(np.zeros((3, 2)), n=1)
    for a, b in ((np.zeros((3, 3)), np.zeros((3, 2))), (np.zeros((3, 2)), np.zeros((3, 3)))):
        with pytest.raises(InvalidInputError, match="planar curves"):
            metrics.swept_error_area(a, b)


def test_swept_error_area_equals_the_shoelace_sum():
    path = np.array([[0.0, 1.0], [1.0, 2.0], [2.0, 2.5]])
    demo = np.array([[0.0, 0.5], [1.0, 0.25], [2.0, 0.0]])
    a = metrics.resample_by_arc_length(path, 7)
    b = metrics.resample_by_arc_length(demo, 7)
    total = 0.0
    for i in range(6):
        q = [a[i], a[i + 1], b[i + 1], b[i]]
        s = sum(q[k][0] * q[(k + 1) % 4][1] - q[(k + 1) % 4][0] * q[k][1] for k in range(4))
        total += 0.5 * abs(s)
    assert metrics.swept_error_area(path, demo, n=7) == pytest.approx(total, rel=1e-12)
    with pytest.raises(InvalidInputError, match=r"^swept_error_area is defined for planar"):
        metrics.swept_error_area(np.zeros((3, 3)), demo)


def test_final_distance_and_velocity_mse_edges():
    path = np.array([[9.0, 9.0], [7.0, 7.0], [4.0, 6.0]])
    assert metrics.final_distance(path, [1.0, 2.0]) == 5.0
    with pytest.raises(InvalidInputError, match=r"X and Xdot must have one shape, got \(2, 2\)"):
        metrics.velocity_mse(LinearDS(np.zeros(2)), np.zeros((2, 2)), np.zeros((3, 2)))
