import json
import sys

import numpy as np
import pytest
from learner_plugin import write_distribution

from lmds import GPMDS, InvalidInputError, LinearDS, LMDSError, lasa
from lmds.exceptions import LearnerLoadError, UnknownLearnerError
from lmds.learners import (
    BUILTIN_NAMES,
    AdditiveGP,
    Learner,
    SupportsParameters,
    SupportsSave,
    describe,
    format_catalogue,
    make,
    names,
    resolve_settings,
)
from lmds.learners.stability import check_stability, find_spurious_points, grid_starts


def _static_check(model: GPMDS) -> Learner:
    """A type checker rejects this function if GPMDS does not satisfy Learner."""
    return model


def _original():
    return LinearDS(np.zeros(2))


@pytest.fixture(scope="module")
def demos():
    """Two CShape training demos (400 pairs) as (X, Xdot) per demo."""
    train = lasa.load("CShape").training_data()
    return [(train.X[train.demo == d], train.Xdot[train.demo == d]) for d in (0, 1)]


def _needs(name):
    if name == "gmr":
        pytest.importorskip("gmr", reason="the gmr learner needs the gmr package")


@pytest.fixture(scope="module")
def trained(demos):
    out = {}
    for name in BUILTIN_NAMES:
        if name == "gmr":
            try:
                import gmr  # noqa: F401
            except ImportError:
                continue
        m = make(name, _original())
        kept = [m.add_demonstration(X, V) for X, V in demos]
        out[name] = (m, kept)
    return out


def test_gpmds_satisfies_the_protocol_unchanged():
    m = GPMDS(_original())
    assert isinstance(m, Learner)
    assert isinstance(m, SupportsParameters) and isinstance(m, SupportsSave)
    assert _static_check(m) is m
    assert not isinstance(object(), Learner)
    assert not isinstance(LinearDS(np.zeros(2)), Learner)  # no add_demonstration, n_points


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_every_registered_learner_satisfies_the_protocol(name, trained, demos):
    _needs(name)
    m, kept = trained[name]
    assert isinstance(m, Learner)
    assert m.dim == 2
    np.testing.assert_array_equal(m.attractor, np.zeros(2))
    assert m.n_points == sum(kept)
    rng = np.random.default_rng(1)
    X = np.concatenate([demos[0][0][::7], rng.uniform(-1.2, 1.2, (40, 2))])
    V = m.velocity_batch(X)
    assert V.shape == X.shape
    rows = np.array([m.velocity(x) for x in X])
    np.testing.assert_allclose(V, rows, rtol=1e-10, atol=1e-12)
    with pytest.raises(InvalidInputError):
        m.add_demonstration(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(InvalidInputError):
        m.velocity(np.zeros(3))


@pytest.mark.parametrize("name", ["gpmds", "gpmds-dense", "additive-gp", "gmr"])
def test_learners_that_learn_reduce_the_heldout_error(name, trained):
    _needs(name)
    held = lasa.load("CShape").heldout()
    m, _ = trained[name]
    base = np.mean((_original().velocity_batch(held.X) - held.Xdot) ** 2)
    mse = np.mean((m.velocity_batch(held.X) - held.Xdot) ** 2)
    assert mse < 0.2 * base


def test_points_kept_by_selection_and_by_dense(trained, demos):
    total = sum(len(X) for X, _ in demos)
    valid = 0
    for X, V in demos:  # GP-MDS's validity rule, computed here independently
        d = np.linalg.norm(X, axis=1)
        valid += int(np.sum((d >= 0.05) & (np.linalg.norm(V, axis=1) > 1e-9)))
    dense, kept_dense = trained["gpmds-dense"]
    assert kept_dense[0] + kept_dense[1] == valid == dense.n_points
    assert trained["gpmds"][0].n_points < 0.7 * valid
    assert trained["additive-gp"][0].n_points < valid
    assert trained["none"][1] == [0, 0]
    if "gmr" in trained:
        assert trained["gmr"][1] == [len(X) for X, _ in demos]
        assert trained["gmr"][0].n_points == total
    # the same pairs again: the selecting learners keep far fewer, the dense one all
    X, V = demos[0]
    for name in ("gpmds", "additive-gp", "gpmds-dense"):
        m = make(name, _original())
        first = m.add_demonstration(X, V)
        again = m.add_demonstration(X, V)
        assert m.n_points == first + again
        if name == "gpmds-dense":
            assert again == first == kept_dense[0]
        else:
            assert again < 0.25 * first


def test_none_is_the_original_ds(trained):
    m, kept = trained["none"]
    f = _original()
    X = np.random.default_rng(0).normal(size=(20, 2))
    np.testing.assert_array_equal(m.velocity_batch(X), f.velocity_batch(X))
    assert kept == [0, 0] and m.n_points == 0


def test_gmr_without_its_package_is_a_learner_load_error(demos, monkeypatch):
    m = make("gmr", _original(), n_components=2)
    monkeypatch.setitem(sys.modules, "gmr", None)  # `import gmr` raises ImportError
    Xd, Vd = demos[0]
    with pytest.raises(LearnerLoadError, match="needs the 'gmr' package") as info:
        m.add_demonstration(Xd[:20], Vd[:20])
    assert isinstance(info.value.__cause__, ImportError)


def test_gmr_is_deterministic_given_its_seed(demos):
    pytest.importorskip("gmr", reason="the gmr learner needs the gmr package")
    X = np.random.default_rng(2).uniform(-1, 1, (30, 2))
    fresh = make("gmr", _original(), n_components=4)
    np.testing.assert_array_equal(fresh.velocity_batch(X), -X)  # no data: f(x)
    out = []
    for seed in (3, 3, 4):
        m = make("gmr", _original(), n_components=4, seed=seed, n_iter=30)
        Xd, Vd = demos[0]
        m.add_demonstration(Xd[:100], Vd[:100])
        m.add_demonstration(Xd[100:], Vd[100:])  # refits on all 200
        assert m.n_points == 200 and m.n_components == 4
        out.append(m.velocity_batch(X))
    np.testing.assert_array_equal(out[0], out[1])
    assert not np.array_equal(out[0], out[2])
    with pytest.raises(InvalidInputError):
        make("gmr", _original(), n_components=0)
    with pytest.raises(InvalidInputError):
        make("gmr", _original(), seed=1.5)


def test_additive_gp_vanishes_beyond_its_radius_and_near_the_attractor(trained):
    m, _ = trained["additive-gp"]
    assert isinstance(m, AdditiveGP) and isinstance(m, SupportsParameters)
    f = _original()
    c = m.locality_radius
    assert c == pytest.approx(np.sqrt(20) * 0.15)
    Xk = m.X
    rng = np.random.default_rng(5)
    cand = rng.uniform(-4, 4, (4000, 2))
    dmin = np.min(np.linalg.norm(cand[:, None] - Xk[None], axis=2), axis=1)
    far = cand[dmin >= c]
    assert len(far) > 100
    np.testing.assert_array_equal(m.velocity_batch(far), f.velocity_batch(far))
    r = m.identity_radius
    assert r == pytest.approx(0.025)
    ang = np.linspace(0, 2 * np.pi, 17)
    near = 0.999 * r * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    np.testing.assert_array_equal(m.velocity_batch(near), f.velocity_batch(near))
    for x in near[:3]:
        np.testing.assert_array_equal(m.velocity(x), f.velocity(x))
        assert m.parameters(x).blend == 0.0
    # and it does change the field at the data
    assert np.abs(m.velocity_batch(Xk[::10]) - f.velocity_batch(Xk[::10])).max() > 0.05


def test_registry_lists_describes_and_rejects_bad_names():
    assert names()[: len(BUILTIN_NAMES)] == list(BUILTIN_NAMES)
    info = describe("gpmds")
    assert info.source == "lmds" and info.summary
    by = {s.name: s for s in info.settings}
    assert by["lengthscale"].default == 0.15 and by["lengthscale"].unit == "u"
    assert by["angle_tol"].unit == "rad" and "float" in by["angle_tol"].type
    assert "angle_tol" not in {s.name for s in describe("gpmds-dense").settings}
    assert describe("none").settings == ()
    text = describe("additive-gp").format()
    assert text.startswith("additive-gp: ") and "residual_tol=0.05" in text
    json.dumps(describe("gmr").to_dict())
    with pytest.raises(UnknownLearnerError, match="valid: gpmds, gpmds-dense") as e:
        make("gpmd", _original())
    assert isinstance(e.value, LMDSError)
    with pytest.raises(UnknownLearnerError, match=r"lenghtscale.*valid: lengthscale"):
        make("gpmds", _original(), lenghtscale=0.2)
    with pytest.raises(UnknownLearnerError, match="angle_tol"):
        make("gpmds-dense", _original(), angle_tol=0.1)
    with pytest.raises(UnknownLearnerError, match=r"\(none\)"):
        make("none", _original(), gain=2.0)
    with pytest.raises(UnknownLearnerError):
        describe("nope")
    with pytest.raises(InvalidInputError):
        make("additive-gp", _original(), lengthscale=-1.0)
    assert resolve_settings("gpmds", lengthscale=0.3)["lengthscale"] == 0.3
    assert resolve_settings("gpmds")["angle_tol"] == 0.1


def test_third_party_learner_through_an_entry_point(tmp_path, monkeypatch):
    write_distribution(
        tmp_path,
        "lmds_damped_plugin",
        "1.2.3",
        [
            "damped = lmds_damped_plugin:make_damped",
            "not-a-learner = lmds_damped_plugin:make_broken",
            "missing = lmds_damped_plugin_nowhere:factory",
        ],
        extra="""

        def make_broken(original):
            return object()
        """,
    )
    assert "damped" not in names()
    monkeypatch.syspath_prepend(str(tmp_path))
    got = names()
    assert {"damped", "not-a-learner", "missing"} <= set(got)  # a broken one does not stop names()
    info = describe("damped")
    assert info.summary == "The original DS slowed down by a constant factor."
    assert info.source == "lmds_damped_plugin 1.2.3"
    assert [(s.name, s.default, s.type) for s in info.settings] == [("factor", 0.5, "float")]
    m = make("damped", _original(), factor=0.25)
    assert isinstance(m, Learner)
    np.testing.assert_allclose(m.velocity(np.array([1.0, 2.0])), [-0.25, -0.5])
    assert m.add_demonstration(np.zeros((3, 2)), np.zeros((3, 2))) == 3
    with pytest.raises(UnknownLearnerError, match="valid: factor"):
        make("damped", _original(), gain=1.0)
    with pytest.raises(LearnerLoadError, match=r"lmds_damped_plugin 1\.2\.3.*cannot be loaded"):
        make("missing", _original())
    with pytest.raises(LearnerLoadError, match=r"lmds_damped_plugin 1\.2\.3.*lacks dim"):
        make("not-a-learner", _original())
    text = format_catalogue()
    assert "damped [lmds_damped_plugin 1.2.3]: The original DS slowed down" in text
    assert "missing: UNAVAILABLE:" in text and "gpmds: GP-MDS" in text


def test_learner_names_and_settings_in_lasa_results():
    from lmds.lasa_benchmark import LasaSettings, evaluate_shape, learner_settings, run_benchmark

    s = LasaSettings().replace(**{"gpmds.lengthscale": 0.2})
    assert learner_settings("gpmds", s)["lengthscale"] == 0.2
    assert learner_settings("gpmds-dense", s)["lengthscale"] == 0.2
    assert learner_settings("additive-gp", s)["lengthscale"] == 0.15  # its own default
    assert learner_settings("gpmds", s, {"lengthscale": 0.3})["lengthscale"] == 0.3
    run = evaluate_shape("Line", learner="additive-gp", learner_overrides={"residual_tol": 0.1})
    res = {r.method: r for r in run.results}
    a = res["additive-gp"]
    assert a.learner == "additive-gp" and a.learner_settings["residual_tol"] == 0.1
    assert a.points_kept == run.model.n_points > 0
    assert res["linear"].learner == "none" and res["linear"].points_kept == 0
    st = res["linear"].stability
    assert st["n_starts"] == 48 + 64 and st["fraction_reached"] == 1.0 and st["n_spurious"] == 0
    json.dumps([r.to_dict() for r in run.results])
    with pytest.raises(UnknownLearnerError):
        run_benchmark(["Line"], learner="additive-gp", learner_overrides={"angle_tol": 1.0})


class _Planted:
    """-x everywhere except near p, where a Gaussian bump turns it into -(x - p)."""

    dim = 2
    attractor = np.zeros(2)
    p = np.array([0.6, 0.4])

    def velocity(self, x):
        w = np.exp(-np.sum((x - self.p) ** 2) / 0.2**2)
        return -w * (x - self.p) - (1 - w) * x


class _Linear:
    dim = 2
    attractor = np.zeros(2)

    def velocity(self, x):
        return -np.asarray(x, dtype=float)


def test_stability_check_finds_a_planted_spurious_attractor():
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    starts = grid_starts(lo, hi, 7)
    assert starts.shape == (49, 2)
    rep = check_stability(_Planted(), starts, lo, hi, np.random.default_rng(0))
    stable = [p for p in rep.spurious if p.stable]
    assert len(stable) == 1
    np.testing.assert_allclose(stable[0].position, _Planted.p, atol=1e-6)
    assert stable[0].speed < 1e-6 and stable[0].max_real_eigenvalue == pytest.approx(-1, abs=1e-3)
    assert rep.n_spurious_stable == 1 and rep.n_spurious <= 2  # plus the saddle between them
    assert rep.fraction_reached < 1.0 and rep.statuses.get("horizon", 0) > 0
    doc = json.loads(json.dumps(rep.to_dict()))
    assert doc["n_spurious_stable"] == 1 and doc["n_starts"] == 49
    again = check_stability(_Planted(), starts, lo, hi, np.random.default_rng(0))
    assert again == rep


def test_stability_check_finds_nothing_in_a_linear_field():
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    rep = check_stability(_Linear(), grid_starts(lo, hi, 5), lo, hi, np.random.default_rng(0))
    assert rep.spurious == () and rep.fraction_reached == 1.0 and rep.n_starts == 25
    assert find_spurious_points(_Linear(), lo, hi, np.random.default_rng(1), n_searches=10) == ()
    with pytest.raises(InvalidInputError):
        grid_starts(hi, lo, 3)
    with pytest.raises(InvalidInputError):
        find_spurious_points(_Linear(), lo, hi, np.random.default_rng(1), speed_threshold=0)
