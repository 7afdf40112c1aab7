"""Tests of LPV-DS (lmds.lpvds) and its learner (lmds.learners.lpvds_learner)."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from lmds import lasa, metrics
from lmds.dynamics import LinearDS
from lmds.exceptions import InvalidInputError, LearnerLoadError, ModelFormatError
from lmds.learners.lpvds_learner import LPVDSLearner
from lmds.learners.stability import check_stability, grid_starts
from lmds.lpvds import LPVDS, fit_lpvds, lyapunov_eigenvalues, min_points, p_objective
from lmds.rollout import rollout


def _spiral_data(dim: int, seed: int, n_traj: int = 4, n_steps: int = 60):
    """Trajectories of a curved, stable field (a position-dependent rotation about x*)."""
    rng = np.random.default_rng(seed)
    att = rng.normal(size=dim)
    W = np.zeros((dim, dim))
    W[0, 1], W[1, 0] = 2.0, -2.0

    def f(x):
        e = x - att
        return -e + np.exp(-0.5 * e @ e) * (W @ e)

    X, V = [], []
    for _ in range(n_traj):
        x = att + rng.normal(size=dim) * 2.0
        for _ in range(n_steps):
            v = f(x)
            X.append(x.copy())
            V.append(v)
            x = x + 0.05 * v
    return np.array(X), np.array(V), att


def _random_data(dim: int, seed: int, n: int = 150):
    """Positions and velocities with no structure at all (any data must give a certificate)."""
    rng = np.random.default_rng(seed)
    att = rng.normal(size=dim)
    X = att + rng.normal(size=(n, dim)) * 3.0
    V = rng.normal(size=(n, dim)) * 5.0
    return X, V, att


@pytest.fixture(scope="module")
def sshape():
    """Sshape, demos 0-3 (all 1000 samples each), pairs at x* dropped; the fitted model."""
    m = lasa.load("Sshape")
    d = m.demos(range(4))
    X, V = np.asarray(d.X), np.asarray(d.Xdot)
    keep = np.linalg.norm(X, axis=1) > 1e-3
    model, info = fit_lpvds(X[keep], V[keep], np.zeros(2))
    return m, X[keep], V[keep], model, info


# --- the certificate ---------------------------------------------------------------------


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_data_give_a_certified_stable_system(dim, seed):
    X, V, att = _random_data(dim, seed)
    model, info = fit_lpvds(X, V, att, n_components=3, seed=seed)
    P = model.P
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.trace(P) == pytest.approx(dim)
    margins = lyapunov_eigenvalues(model.A, P)
    assert margins.max() < 0
    np.testing.assert_array_equal(margins, model.lyapunov_margins)
    assert info.max_lyapunov_eigenvalue == pytest.approx(margins.max())
    assert info.solver_status == "optimal"
    # Vdot = 2 (x - x*)^T P f(x) < 0 away from x*, anywhere (here up to 100 data radii out)
    rng = np.random.default_rng(100 + seed)
    Y = att + rng.normal(size=(2000, dim)) * rng.choice([0.01, 1.0, 100.0], size=(2000, 1))
    vdot = np.einsum("ni,ij,nj->n", Y - att, P, model.velocity_batch(Y))
    assert (vdot < 0).all()


@pytest.mark.parametrize("dim", [2, 3])
def test_rollouts_converge_to_the_attractor(dim):
    X, V, att = _spiral_data(dim, seed=dim)
    model, info = fit_lpvds(X, V, att, n_components=4)
    rng = np.random.default_rng(7)
    for x0 in att + rng.normal(size=(6, dim)) * 2.0:
        r = rollout(model, x0)
        assert r.success, r.status
        # V decreases along the path (the certificate seen on the integrated trajectory)
        assert (np.diff(model.lyapunov(r.path)) < 0).all()
    # the field fits these curved data well (the velocities' mean square is ~2)
    assert info.velocity_mse < 0.05 * np.mean(V**2)


def test_no_spurious_point_is_found():
    X, V, att = _spiral_data(2, seed=5)
    model, _ = fit_lpvds(X, V, att, n_components=4)
    lo, hi = att - 4.0, att + 4.0
    report = check_stability(
        model,
        grid_starts(lo, hi, 4),
        lo,
        hi,
        np.random.default_rng(0),
        n_searches=24,
    )
    assert report.fraction_reached == 1.0
    assert report.n_spurious == 0


def test_p_fit_does_not_do_worse_than_the_identity():
    X, V, att = _spiral_data(2, seed=3)
    model, info = fit_lpvds(X, V, att, n_components=3)
    J = p_objective(model.P, X - att, V)
    assert J == pytest.approx(info.p_objective, rel=1e-9, abs=1e-15)
    assert J <= p_objective(np.eye(2), X - att, V)
    assert info.p_violations == int(np.sum(np.einsum("ni,ij,nj->n", X - att, model.P, V) > 0))


def test_responsibilities_are_finite_and_sum_to_one_far_away():
    X, V, att = _spiral_data(2, seed=1)
    model, _ = fit_lpvds(X, V, att, n_components=4)
    far = np.array([[1e6, -1e6], [1e3, 0.0], att])
    G = model.responsibilities(far)
    assert G.shape == (3, model.n_components)
    assert np.isfinite(G).all()
    np.testing.assert_allclose(G.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(model.velocity(att), np.zeros(2))
    np.testing.assert_allclose(model.b, -(model.A @ att))


# --- a real LASA shape -------------------------------------------------------------------


def test_lasa_shape_is_reproduced(sshape):
    m, X, V, model, info = sshape
    assert info.n_points == len(X)
    assert info.n_gmm_points == 1000  # the EM's subsample
    # measured (Sshape): velocity MSE 0.019 [normalised units^2], 8 % of the mean square
    assert info.velocity_mse < 0.15 * np.mean(V**2)
    assert info.velocity_mse == pytest.approx(metrics.velocity_mse(model, X, V))
    assert lyapunov_eigenvalues(model.A, model.P).max() < 0
    for i in range(4):
        r = rollout(model, m.positions[i][0])
        assert r.success
        # measured: 0.010-0.027 for demos 0-3 (the motion's extent is about 1)
        assert metrics.mean_reference_distance(r.path, m.positions[i]) < 0.06


def test_round_trip_through_json_is_exact(sshape):
    model = sshape[3]
    spec = json.loads(json.dumps(model.to_dict()))
    assert spec["kind"] == "lpv-ds"
    again = LPVDS.from_dict(spec)
    for name in ("attractor", "priors", "means", "covariances", "A", "P"):
        np.testing.assert_array_equal(getattr(again, name), getattr(model, name))
    Y = np.random.default_rng(0).normal(size=(50, 2))
    np.testing.assert_array_equal(again.velocity_batch(Y), model.velocity_batch(Y))
    np.testing.assert_array_equal(again.velocity(Y[0]), model.velocity(Y[0]))
    assert again.to_dict() == model.to_dict()


def test_same_seed_gives_identical_parameters():
    X, V, att = _spiral_data(3, seed=4)
    a, _ = fit_lpvds(X, V, att, n_components=4, seed=3)
    b, _ = fit_lpvds(X, V, att, n_components=4, seed=3)
    for name in ("priors", "means", "covariances", "A", "P"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_scs_solver_gives_a_certified_system_close_to_clarabel():
    X, V, att = _spiral_data(2, seed=2)
    _, ia = fit_lpvds(X, V, att, n_components=3)
    b, ib = fit_lpvds(X, V, att, n_components=3, solver="SCS")
    assert ib.solver == "SCS" and b.lyapunov_margins.max() < 0
    assert ib.velocity_mse == pytest.approx(ia.velocity_mse, rel=0.05, abs=1e-4)


def test_properties_are_read_only(sshape):
    model = sshape[3]
    with pytest.raises(ValueError):
        model.A[0, 0, 0] = 1.0
    with pytest.raises(ValueError):
        model.P[0, 0] = 1.0


# --- bad input ---------------------------------------------------------------------------


def _ok():
    return _spiral_data(2, seed=0, n_traj=2, n_steps=20)


def test_non_finite_values_are_refused():
    X, V, att = _ok()
    X = X.copy()
    X[3, 1] = np.nan
    with pytest.raises(
        InvalidInputError, match=r"X must be finite; first bad entry at index \(.*3.*, .*1.*\)"
    ):
        fit_lpvds(X, V, att)
    with pytest.raises(InvalidInputError, match="attractor must be a finite vector"):
        fit_lpvds(*_ok()[:2], np.array([0.0, np.inf]))


def test_wrong_shapes_are_refused():
    X, V, att = _ok()
    with pytest.raises(InvalidInputError, match=r"Xdot must have shape \(N, 2\)"):
        fit_lpvds(X, V[:, :1], att)
    with pytest.raises(InvalidInputError, match="same number of rows, got 40 and 39"):
        fit_lpvds(X, V[:-1], att)
    with pytest.raises(InvalidInputError, match=r"X must have shape \(N, 3\)"):
        fit_lpvds(X, V, np.zeros(3))


def test_too_few_points_say_how_many_are_needed():
    X, V, att = _ok()
    assert min_points(8, 2) == 24
    with pytest.raises(InvalidInputError, match=r"8 components in 2-D need at least 24.*got 20"):
        fit_lpvds(X[:20], V[:20], att, n_components=8)
    fit_lpvds(X[:24], V[:24], att, n_components=8)  # exactly enough


def test_points_at_the_attractor_are_refused():
    X, V, att = _ok()
    X = X.copy()
    X[5] = att + 1e-7
    with pytest.raises(InvalidInputError, match=r"1 pairs lie within attractor_tol=1e-06.*row 5"):
        fit_lpvds(X, V, att)
    fit_lpvds(X, V, att, attractor_tol=1e-8)  # the tolerance is the caller's


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_components": 0}, "n_components must be >= 1, got 0"),
        ({"n_components": 2.0}, "n_components must be an integer"),
        ({"seed": -1}, "seed must be >= 0"),
        ({"eps": 0.0}, "eps must be finite and > 0"),
        ({"solver": "MOSEK"}, "solver must be one of CLARABEL, SCS, got 'MOSEK'"),
        ({"p_min_eig": 1.0}, r"p_min_eig must be in \(0, 1\)"),
        ({"max_gmm_points": 5}, "max_gmm_points must be >= 24"),
    ],
)
def test_bad_settings_are_refused(kwargs, message):
    X, V, att = _ok()
    with pytest.raises(InvalidInputError, match=message):
        fit_lpvds(X, V, att, **({"n_components": 8} | kwargs))


def test_no_motion_is_refused():
    X, _, att = _ok()
    with pytest.raises(InvalidInputError, match="Xdot is zero everywhere"):
        fit_lpvds(X, np.zeros_like(X), att)


def test_constructor_refuses_an_uncertified_system(sshape):
    spec = sshape[3].to_dict()
    A = np.array(spec["A"])
    A[1] = -A[1]  # now A_1^T P + P A_1 is positive definite
    with pytest.raises(InvalidInputError, match=r"negative definite for every k.*components \[1\]"):
        LPVDS(spec["attractor"], spec["priors"], spec["means"], spec["covariances"], A, spec["P"])
    with pytest.raises(ModelFormatError, match="invalid LPV-DS description"):
        LPVDS.from_dict({**spec, "A": A.tolist()})
    with pytest.raises(ModelFormatError, match=r"lacks \['P'\]"):
        LPVDS.from_dict({k: v for k, v in spec.items() if k != "P"})
    with pytest.raises(ModelFormatError, match="not an LPV-DS description"):
        LPVDS.from_dict({**spec, "kind": "seds"})


def test_missing_cvxpy_is_a_load_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)  # `import cvxpy` raises ImportError
    with pytest.raises(LearnerLoadError, match="needs the 'cvxpy' package"):
        fit_lpvds(*_ok(), n_components=2)


# --- the learner -------------------------------------------------------------------------


def test_learner_returns_f_before_data_and_refits_on_every_demonstration():
    X, V, att = _spiral_data(2, seed=6, n_traj=2, n_steps=50)
    f = LinearDS(att, gain=2.0)
    learner = LPVDSLearner(f, n_components=3)
    Y = att + np.random.default_rng(1).normal(size=(20, 2))
    np.testing.assert_array_equal(learner.velocity_batch(Y), f.velocity_batch(Y))
    np.testing.assert_array_equal(learner.velocity(Y[0]), f.velocity(Y[0]))
    assert learner.n_points == 0 and learner.model is None and learner.n_components == 0

    # a demonstration ending on x*: the pair at x* is dropped, the rest kept
    X1 = np.vstack([X[:50], att])
    V1 = np.vstack([V[:50], np.zeros(2)])
    assert learner.add_demonstration(X1, V1) == 50
    first = learner.model
    assert first is not None and learner.n_points == 50 and learner.fit_info.n_points == 50
    np.testing.assert_array_equal(learner.velocity_batch(Y), first.velocity_batch(Y))
    np.testing.assert_array_equal(learner.velocity(Y[0]), first.velocity(Y[0]))

    assert learner.add_demonstration(X[50:], V[50:]) == 50
    second = learner.model
    assert second is not first and learner.n_points == 100
    # the re-fit is the fit on every pair seen
    ref, _ = fit_lpvds(X, V, att, n_components=3, attractor_tol=1e-3)
    for name in ("priors", "means", "covariances", "A", "P"):
        np.testing.assert_array_equal(getattr(second, name), getattr(ref, name))
    assert np.linalg.norm(learner.attractor - att) == 0


def test_learner_with_few_pairs_fits_fewer_components():
    X, V, att = _spiral_data(3, seed=8, n_traj=1, n_steps=12)
    learner = LPVDSLearner(LinearDS(att), n_components=8)
    assert learner.add_demonstration(X[:3], V[:3]) == 3  # < d + 1: still f
    assert learner.model is None
    np.testing.assert_array_equal(learner.velocity(X[0]), LinearDS(att).velocity(X[0]))
    assert learner.add_demonstration(X[3:], V[3:]) == 9  # 12 pairs: 3 components in 3-D
    assert learner.n_components == 3
    assert learner.model.lyapunov_margins.max() < 0


def test_learner_refuses_bad_settings_and_pairs():
    f = LinearDS(np.zeros(2))
    with pytest.raises(InvalidInputError, match="n_components must be >= 1"):
        LPVDSLearner(f, n_components=0)
    with pytest.raises(InvalidInputError, match="solver must be one of"):
        LPVDSLearner(f, solver="ECOS")
    with pytest.raises(
        InvalidInputError, match=r"max_gmm_points must be >= n_components \(d \+ 1\) = 24"
    ):
        LPVDSLearner(f, max_gmm_points=10)
    with pytest.raises(InvalidInputError, match="original must be an lmds DynamicalSystem"):
        LPVDSLearner("f")
    learner = LPVDSLearner(f)
    with pytest.raises(InvalidInputError, match="same number of rows"):
        learner.add_demonstration(np.ones((3, 2)), np.ones((2, 2)))
    assert learner.add_demonstration(np.zeros((0, 2)), np.zeros((0, 2))) == 0
