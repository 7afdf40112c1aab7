import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from lmds import InvalidInputError, rotations

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


@given(arrays(float, 3, elements=finite))
@example(np.zeros(3))  # no rotation: the small-angle branch
@example(np.array([0.0, 0.0, 1e-13]))  # under SMALL_ANGLE (1e-12): the identity
@example(np.array([0.0, 2e-12, 0.0]))  # just over it: Rodrigues' formula
@example(np.array([math.pi, 0.0, 0.0]))  # a half turn
@example(np.array([0.0, -2.0 * math.pi, 0.0]))  # a full turn: the identity again
@example(np.full(3, -10.0))  # the corner of the drawn range
def test_rodrigues_matches_scipy(theta):
    R = rotations.rotation_matrix(theta, 3)
    np.testing.assert_allclose(R, Rotation.from_rotvec(theta).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3, 4, 5])
def test_expm_of_skew_is_the_closed_form_and_orthogonal(dim):
    from scipy.linalg import expm

    rng = np.random.default_rng(dim)
    for _ in range(20):
        theta = rng.normal(size=rotations.num_params(dim))
        R = rotations.rotation_matrix(theta, dim)
        np.testing.assert_allclose(R, expm(rotations.skew(theta, dim)), atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(dim), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(rotations.unskew(rotations.skew(theta, dim)), theta)


def test_2d_angle_convention_is_counter_clockwise():
    R = rotations.rotation_matrix(np.array([math.pi / 2]), 2)
    np.testing.assert_allclose(R @ [1.0, 0.0], [0.0, 1.0], atol=1e-15)


@settings(max_examples=200)
@given(st.integers(2, 5).flatmap(lambda d: st.tuples(*[arrays(float, d, elements=finite)] * 2)))
@example((np.array([1.0, 0.0]), np.array([-1.0, 0.0])))  # 2-D anti-parallel: phi = +pi
@example((np.array([0.0, 1.0]), np.array([0.0, -3.0])))  # atan2 at -pi, mapped to +pi
@example((np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0, 6.0])))  # parallel: the identity
@example((np.array([1.0, 2.0, 3.0]), np.array([-1.0, -2.0, -3.0])))  # anti-parallel, 3-D
@example((np.array([0.0, 0.0, 0.0, 5.0]), np.array([0.0, 0.0, 0.0, -0.5])))  # 4-D, on an axis
@example((np.array([1.0, -1.0, 1.0, -1.0, 1.0]), np.array([-1.0, 1.0, -1.0, 1.0, -1.0])))
@example((np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])))  # a quarter turn
@example((np.array([1.0, 1e-13, 0.0]), np.array([1.0, 0.0, 0.0])))  # within PARALLEL_TOL
@example((np.zeros(3), np.array([1.0, 0.0, 0.0])))  # no direction: the identity
def test_minimal_rotation_maps_direction_by_the_angle_between(uv):
    u, v = uv
    dim = u.shape[0]
    theta = rotations.minimal_rotation(u, v)
    R = rotations.rotation_matrix(theta, dim)
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < 1e-6 or nv < 1e-6:
        return
    np.testing.assert_allclose(R @ (u / nu), v / nv, atol=1e-7)
    angle = math.acos(np.clip(u @ v / (nu * nv), -1, 1))
    # the rotation angle is the angle between the vectors (the rotation is minimal)
    assert math.acos(np.clip((np.trace(R) - (dim - 2)) / 2, -1, 1)) == pytest.approx(
        angle, abs=1e-6
    )


@pytest.mark.parametrize("dim", [2, 3, 4])
def test_degenerate_cases_are_defined(dim):
    u = np.zeros(dim)
    u[0] = 2.0
    zero = np.zeros(dim)
    p = rotations.num_params(dim)
    np.testing.assert_array_equal(rotations.minimal_rotation(zero, u), np.zeros(p))
    np.testing.assert_array_equal(rotations.minimal_rotation(u, zero), np.zeros(p))
    np.testing.assert_array_equal(rotations.minimal_rotation(u, 3 * u), np.zeros(p))
    theta = rotations.minimal_rotation(u, -u)
    assert np.linalg.norm(theta) == pytest.approx(math.pi)
    R = rotations.rotation_matrix(theta, dim)
    np.testing.assert_allclose(R @ u, -u, atol=1e-12)
    # deterministic
    np.testing.assert_array_equal(theta, rotations.minimal_rotation(u, -u))
    if dim == 2:
        assert theta[0] == math.pi


def test_rotate_batch_matches_matrices():
    rng = np.random.default_rng(1)
    for dim in (2, 3, 4):
        th = rng.normal(size=(7, rotations.num_params(dim)))
        th[0] = 0.0
        V = rng.normal(size=(7, dim))
        out = rotations.rotate_batch(th, V)
        ref = np.array([rotations.rotation_matrix(t, dim) @ v for t, v in zip(th, V, strict=True)])
        np.testing.assert_allclose(out, ref, atol=1e-12)


def test_unwrap_from_end_is_anchored_at_the_end_and_continuous():
    true = np.linspace(5.0, 0.3, 50)  # crosses pi and 2 pi going backwards from the end
    wrapped = rotations.wrap_angle(true)
    out = rotations.unwrap_from_end(wrapped)
    np.testing.assert_allclose(out, true, atol=1e-12)
    assert -math.pi < out[-1] <= math.pi
    # a forward unwrap of a sequence whose start lies on another branch differs
    shifted = true + 2 * math.pi
    np.testing.assert_allclose(rotations.unwrap_from_end(rotations.wrap_angle(shifted)), true)


def test_wrap_angle_interval():
    w = rotations.wrap_angle(np.array([-math.pi, math.pi, 3 * math.pi, 0.0]))
    np.testing.assert_allclose(w, [math.pi, math.pi, math.pi, 0.0])


def test_bad_input():
    with pytest.raises(InvalidInputError):
        rotations.rotation_matrix(np.zeros(2), 3)
    with pytest.raises(InvalidInputError):
        rotations.minimal_rotation(np.zeros(2), np.zeros(3))
    with pytest.raises(InvalidInputError):
        rotations.minimal_rotation(np.array([np.nan, 1.0]), np.ones(2))
    with pytest.raises(InvalidInputError):
        rotations.num_params(1)
