import numpy as np
import pytest

from lmds import InvalidInputError, LimitCycleDS, LinearDS, ModelFormatError, ds_from_dict


def test_linear_scalar_and_matrix_gain():
    f = LinearDS([1.0, 2.0], gain=2.0)
    np.testing.assert_allclose(f.velocity([2.0, 2.0]), [-2.0, 0.0])
    A = np.array([[2.0, 1.0], [-1.0, 1.0]])  # not symmetric, symmetric part PD
    g = LinearDS([0.0, 0.0], gain=A)
    x = np.array([0.3, -0.7])
    np.testing.assert_allclose(g.velocity(x), -A @ x)
    X = np.random.default_rng(0).normal(size=(5, 2))
    np.testing.assert_allclose(g.velocity_batch(X), -(X @ A.T))
    np.testing.assert_allclose(f.velocity_batch(X), np.array([f.velocity(x) for x in X]))


def test_speed_cap_keeps_direction_and_equilibrium():
    f = LinearDS(np.zeros(3), gain=1.0, max_speed=0.5)
    v = f.velocity([3.0, 0.0, 4.0])
    assert np.linalg.norm(v) == pytest.approx(0.5)
    np.testing.assert_allclose(v / np.linalg.norm(v), [-0.6, 0.0, -0.8])
    np.testing.assert_allclose(f.velocity([0.1, 0.0, 0.0]), [-0.1, 0.0, 0.0])
    np.testing.assert_array_equal(f.velocity(np.zeros(3)), np.zeros(3))
    V = f.velocity_batch(np.array([[3.0, 0.0, 4.0], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(V[0], v)
    np.testing.assert_array_equal(V[1], 0.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"attractor": [0.0, 0.0], "gain": -1.0},
        {"attractor": [0.0, 0.0], "gain": np.array([[1.0, 0.0], [0.0, -1.0]])},
        {"attractor": [0.0, 0.0], "gain": np.eye(3)},
        {"attractor": [np.nan, 0.0]},
        {"attractor": [0.0, 0.0], "max_speed": 0.0},
    ],
)
def test_linear_rejects_bad_arguments(kwargs):
    with pytest.raises(InvalidInputError):
        LinearDS(**kwargs)


def test_wrong_shape_and_nan_queries():
    f = LinearDS(np.zeros(2))
    for bad in ([1.0, 2.0, 3.0], [np.nan, 0.0], [[1.0, 2.0]]):
        with pytest.raises(InvalidInputError, match=r"shape|finite"):
            f.velocity(bad)
    with pytest.raises(InvalidInputError):
        f.velocity_batch(np.zeros((3, 3)))
    with pytest.raises(InvalidInputError):
        f.velocity_batch(np.array([[np.inf, 0.0]]))


def _integrate(f, x, dt=1e-3, steps=20000):
    for _ in range(steps):
        x = x + dt * f.velocity(x)
    return x


def test_limit_cycle_2d_converges_to_the_circle():
    f = LimitCycleDS([1.0, -1.0], radius=0.5, angular_speed=2.0)
    for x0 in ([1.05, -1.0], [3.0, 2.0]):
        x = _integrate(f, np.array(x0))
        assert np.linalg.norm(x - [1.0, -1.0]) == pytest.approx(0.5, abs=1e-3)
    # counter-clockwise with the given angular speed on the circle
    v = f.velocity([1.5, -1.0])
    np.testing.assert_allclose(v, [0.0, 1.0], atol=1e-12)


def test_limit_cycle_3d_lies_in_its_plane():
    n = np.array([0.0, 1.0, 1.0]) / np.sqrt(2)
    f = LimitCycleDS([0.0, 0.0, 0.5], radius=0.1, angular_speed=-3.0, normal=n)
    x = _integrate(f, np.array([0.2, 0.3, 0.4]))
    e = x - [0.0, 0.0, 0.5]
    assert abs(e @ n) < 1e-6
    assert np.linalg.norm(e) == pytest.approx(0.1, abs=1e-3)  # explicit Euler bias
    assert f.velocity(x) @ np.cross(n, e) < 0  # clockwise about n


def test_round_trip_through_dict():
    for f in (
        LinearDS([0.1, 0.2, 0.3], gain=np.diag([1.0, 2.0, 3.0]), max_speed=0.3),
        LinearDS([0.0, 0.0], gain=1.5),
        LimitCycleDS([0.0, 0.0, 0.0], 0.2, 1.0, normal=[1.0, 0.0, 0.0]),
    ):
        g = ds_from_dict(f.to_dict())
        x = np.full(f.dim, 0.7)
        np.testing.assert_array_equal(f.velocity(x), g.velocity(x))
    with pytest.raises(ModelFormatError, match="valid"):
        ds_from_dict({"type": "Nope"})
