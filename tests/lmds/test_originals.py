"""A learned original DS: lmds.originals, ds_from_dict of the learned kinds, and the
LASA benchmark on a SEDS original (GP-MDS reshaping SEDS, the paper's own setting)."""

from __future__ import annotations

import numpy as np
import pytest

from lmds import GPMDS, LinearDS, ds_from_dict, lasa
from lmds.exceptions import InvalidInputError, UnknownNameError
from lmds.lasa_benchmark import LasaSettings, evaluate_shape, lasa_original, method_name
from lmds.learners import make
from lmds.learners.stability import check_stability, grid_starts
from lmds.originals import ORIGINALS, fit_original


@pytest.fixture(scope="module")
def angle():
    return lasa.load("Angle").training_data()


def test_linear_ignores_the_data_and_takes_only_gain(angle):
    f = fit_original("linear", angle.X, angle.Xdot, np.zeros(2), gain=2.0)
    assert isinstance(f, LinearDS)
    np.testing.assert_allclose(f.velocity(np.array([1.0, 0.5])), [-2.0, -1.0])
    with pytest.raises(InvalidInputError, match="only gain"):
        fit_original("linear", angle.X, angle.Xdot, np.zeros(2), n_components=3)


@pytest.mark.parametrize("kind", ["seds", "lpv-ds"])
def test_a_learned_original_is_stable_and_round_trips(angle, kind):
    # The demos end at the target: those pairs are dropped, not refused.
    assert (np.linalg.norm(angle.X, axis=1) <= 1e-6).any()
    f = fit_original(kind, angle.X, angle.Xdot, np.zeros(2), seed=0, n_components=3)
    np.testing.assert_array_equal(f.attractor, np.zeros(2))
    # it follows the demos far better than the straight line does
    mse = float(np.mean(np.sum((f.velocity_batch(angle.X) - angle.Xdot) ** 2, axis=1)))
    line = float(np.mean(np.sum((-angle.X - angle.Xdot) ** 2, axis=1)))
    assert mse < 0.5 * line
    g = ds_from_dict(f.to_dict())
    assert type(g) is type(f)
    X = angle.X[::37]
    np.testing.assert_array_equal(g.velocity_batch(X), f.velocity_batch(X))
    lo, hi = angle.X.min(0) - 0.2, angle.X.max(0) + 0.2
    report = check_stability(
        f, grid_starts(lo, hi, 4), lo, hi, np.random.default_rng(0), n_searches=8
    )
    assert report.fraction_reached == 1.0 and report.n_spurious == 0
    # GP-MDS on it keeps its guarantee: the reshaped field still reaches x*
    model = GPMDS(f, lengthscale=0.15)
    model.add_demonstration(angle.X[:200], angle.Xdot[:200])
    report = check_stability(
        model, grid_starts(lo, hi, 4), lo, hi, np.random.default_rng(1), n_searches=8
    )
    assert report.fraction_reached == 1.0 and report.n_spurious == 0


def test_bad_input_to_fit_original(angle):
    with pytest.raises(UnknownNameError, match="valid: linear, seds, lpv-ds"):
        fit_original("spline", angle.X, angle.Xdot, np.zeros(2))
    with pytest.raises(InvalidInputError, match="same number of rows"):
        fit_original("seds", angle.X, angle.Xdot[:-1], np.zeros(2))
    with pytest.raises(InvalidInputError, match="attractor must have shape"):
        fit_original("seds", angle.X, angle.Xdot, np.zeros((2, 1)))
    bad = angle.X.copy()
    bad[3, 1] = np.nan
    with pytest.raises(InvalidInputError, match="finite"):
        fit_original("lpv-ds", bad, angle.Xdot, np.zeros(2))
    assert ORIGINALS[0] == "linear"


def test_lasa_benchmark_on_a_seds_original():
    settings = LasaSettings(original="seds")
    f, fit_s = lasa_original("Angle", settings)
    assert fit_s > 0 and type(f).__name__ == "SEDS"
    assert method_name("gpmds", settings) == "gpmds@seds"
    assert method_name("gpmds") == "gpmds"
    run = evaluate_shape("Angle", settings, stability=False)
    by = {r.method: r for r in run.results}
    assert set(by) == {"gpmds@seds", "seds"}
    assert by["seds"].learner == "none" and by["seds"].learn_s > 0
    assert by["gpmds@seds"].learner == "gpmds" and by["gpmds@seds"].original == "seds"
    # the learner reshapes the fitted original, which is the seds row's field exactly
    assert run.model.original.to_dict() == f.to_dict()
    assert by["gpmds@seds"].success_rate["all"] == 1.0


def test_registry_builds_the_stable_rivals(angle):
    for name in ("seds", "lpv-ds"):
        model = make(name, LinearDS(np.zeros(2)), n_components=3)
        assert model.n_points == 0
        np.testing.assert_allclose(model.velocity(np.array([0.5, 0.5])), [-0.5, -0.5])
        kept = model.add_demonstration(angle.X, angle.Xdot)
        assert 0 < kept == model.n_points < len(angle.X)  # the pairs at x* are dropped
