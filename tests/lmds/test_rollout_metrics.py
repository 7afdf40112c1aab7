import math

import numpy as np
import pytest

from lmds import InvalidInputError, LimitCycleDS, LinearDS, RolloutStatus, metrics, rollout


class Field:
    """A hand-made field for the rollout statuses."""

    def __init__(self, fn, dim=2):
        self.fn, self.dim, self.attractor = fn, dim, np.zeros(dim)

    def velocity(self, x):
        return self.fn(x)


def test_linear_reaches_the_target():
    res = rollout(LinearDS(np.array([0.5, 0.5])), np.array([1.5, -0.5]))
    assert res.status is RolloutStatus.TARGET and res.success
    assert res.final_distance == pytest.approx(0.01, abs=1e-6)
    np.testing.assert_array_equal(res.path[0], [1.5, -0.5])
    assert res.times[-1] == pytest.approx(math.log(math.sqrt(2) / 0.01), rel=1e-3)
    assert np.all(np.diff(res.times) <= 0.25 + 1e-12)  # max_step


def test_escape_horizon_and_failure():
    assert rollout(Field(lambda x: x), np.array([0.5, 0.0])).status is RolloutStatus.ESCAPED
    cycle = LimitCycleDS(np.zeros(2), radius=0.5, angular_speed=1.0)
    res = rollout(cycle, np.array([0.5, 0.0]), horizon=10.0)
    assert res.status is RolloutStatus.HORIZON and res.times[-1] == pytest.approx(10.0)
    nan = rollout(Field(lambda x: np.full(2, np.nan)), np.array([1.0, 0.0]))
    assert nan.status is RolloutStatus.FAILED and not nan.success
    shape = rollout(Field(lambda x: np.zeros(3)), np.array([1.0, 0.0]))
    assert shape.status is RolloutStatus.FAILED
    budget = rollout(cycle, np.array([0.5, 0.0]), horizon=1e4, max_evaluations=100)
    assert budget.status is RolloutStatus.FAILED and budget.n_evaluations == 101


def test_start_inside_the_target_succeeds_at_once():
    res = rollout(LinearDS(np.zeros(2)), np.array([0.005, 0.0]))
    assert res.success and res.n_evaluations == 0 and len(res.path) == 1


def test_rollout_rejects_bad_start():
    with pytest.raises(InvalidInputError):
        rollout(LinearDS(np.zeros(2)), np.array([np.nan, 0.0]))
    with pytest.raises(InvalidInputError):
        rollout(LinearDS(np.zeros(2)), np.zeros(3))


def test_resample_by_arc_length():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 3.0]])
    out = metrics.resample_by_arc_length(path, 5)
    np.testing.assert_allclose(out, [[0, 0], [1, 0], [1, 1], [1, 2], [1, 3]])
    assert metrics.resample_by_arc_length(np.ones((3, 2)), 4).shape == (4, 2)


def test_mean_reference_distance():
    ref = np.stack([np.linspace(0, 1, 1000), np.zeros(1000)], axis=1)
    assert metrics.mean_reference_distance(ref[::10], ref) == pytest.approx(0.0, abs=1e-12)
    shifted = ref[::10] + [0.0, 0.1]
    assert metrics.mean_reference_distance(shifted, ref) == pytest.approx(0.1)


def _dtw_reference(a, b):
    """Textbook O(nm) DTW with Euclidean cost, as the test oracle."""
    n, m = len(a), len(b)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = np.linalg.norm(a[i - 1] - b[j - 1])
            D[i, j] = c + min(D[i - 1, j], D[i, j - 1], D[i - 1, j - 1])
    return D[n, m]


def test_symmetric_mean_distance_sees_a_skipped_part():
    ref = np.stack([np.linspace(0.0, 1.0, 101), np.zeros(101)], axis=1)
    assert metrics.symmetric_mean_distance(ref, ref) == pytest.approx(0.0, abs=1e-12)
    half = ref[50:]  # on the reference all along, but skips its first half
    assert metrics.mean_reference_distance(half, ref) < 0.005  # resampled between ref points
    # reference -> path: the skipped half averages 0.25 over half the samples
    assert metrics.symmetric_mean_distance(half, ref) == pytest.approx(0.5 * 0.125, abs=0.01)
    shifted = ref + np.array([0.0, 0.1])
    assert metrics.symmetric_mean_distance(shifted, ref) == pytest.approx(0.1, abs=1e-9)
    a, b = half, shifted
    assert metrics.symmetric_mean_distance(a, b) == pytest.approx(
        metrics.symmetric_mean_distance(b, a), abs=1e-12
    )
    with pytest.raises(InvalidInputError):
        metrics.symmetric_mean_distance(ref, np.zeros((3, 3)))
    # the largest gap: the skipped half's far end, 0.5 from the path; a shift's offset
    assert metrics.reference_gap(half, ref) == pytest.approx(0.5, abs=0.01)
    assert metrics.reference_gap(ref, half) == pytest.approx(0.0, abs=0.01)
    assert metrics.reference_gap(shifted, ref) == pytest.approx(0.1, abs=1e-9)


def test_dtw_matches_the_textbook_recursion():
    rng = np.random.default_rng(0)
    a = np.cumsum(rng.normal(size=(40, 2)), axis=0)
    b = np.cumsum(rng.normal(size=(60, 2)), axis=0)
    ra = metrics.resample_by_arc_length(a, 100)
    rb = metrics.resample_by_arc_length(b, 100)
    assert metrics.dtw_distance(a, b) == pytest.approx(_dtw_reference(ra, rb) / 100, rel=1e-9)
    assert metrics.dtw_distance(a, a) == pytest.approx(0.0, abs=1e-12)


def test_swept_error_area_of_parallel_lines():
    a = np.stack([np.linspace(0, 2, 50), np.zeros(50)], axis=1)
    b = a + [0.0, 0.5]
    assert metrics.swept_error_area(a, b) == pytest.approx(1.0)
    with pytest.raises(InvalidInputError):
        metrics.swept_error_area(np.zeros((3, 3)), np.zeros((3, 3)))


def test_velocity_mse_and_final_distance():
    f = LinearDS(np.zeros(2))
    X = np.array([[1.0, 0.0], [0.0, 2.0]])
    assert metrics.velocity_mse(f, X, -X) == 0.0
    assert metrics.velocity_mse(f, X, np.zeros((2, 2))) == pytest.approx(1.25)
    assert metrics.final_distance(X, np.zeros(2)) == pytest.approx(2.0)
