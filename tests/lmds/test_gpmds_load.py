"""GPMDS.load on malformed files: always ModelFormatError naming the file, never pickle."""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from lmds import GPMDS, LinearDS, ModelFormatError


def _demo(n=120):
    t = np.linspace(0.0, 1.0, n)
    a = 2 * math.pi * 1.2 * t
    X = np.stack([(1 - t) * np.cos(a), (1 - t) * np.sin(a)], axis=1)
    return X, np.gradient(X, t, axis=0) / 4.0


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A real saved model: (its bytes, its arrays, its meta dict, the model)."""
    m = GPMDS(LinearDS(np.zeros(2)))
    m.add_demonstration(*_demo())
    path = tmp_path_factory.mktemp("model") / "m.npz"
    m.save(path)
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    return path.read_bytes(), arrays, json.loads(str(arrays["meta"])), m


class Draws:
    """A stand-in for ``st.data()`` in an ``@example``: ``draw`` returns the given values in turn.

    An integer below zero counts from the end of the drawn range (-1: its largest value),
    since the range depends on the saved file; each value must lie in its strategy's range.
    """

    def __init__(self, *values):
        self.values = list(values)

    def draw(self, strategy, label=None):
        value = self.values.pop(0)
        inner = getattr(strategy, "wrapped_strategy", strategy)
        if isinstance(value, int) and hasattr(inner, "end"):  # st.integers(start, end)
            value = inner.end + 1 + value if value < 0 else value
            assert inner.start <= value <= inner.end, (value, inner)
        elif hasattr(inner, "elements"):  # st.sampled_from
            assert value in inner.elements, value
        return value

    def __repr__(self):
        return f"Draws{tuple(self.values)!r}"


def expect_format_error(path, match=None):
    with pytest.raises(ModelFormatError) as info:
        GPMDS.load(path)
    msg = str(info.value)
    assert str(path) in msg
    assert "allow_pickle" not in msg
    if match is not None:
        assert match in msg, msg
    return msg


def write(tmp_path, arrays, meta=None, name="bad.npz"):
    arrays = dict(arrays)
    if meta is not None:
        arrays["meta"] = np.array(json.dumps(meta) if not isinstance(meta, str) else meta)
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


def test_a_real_model_loads_bit_exact(tmp_path, saved):
    data, _, _, m = saved
    path = tmp_path / "ok.npz"
    path.write_bytes(data)
    loaded = GPMDS.load(path)
    Q = np.random.default_rng(0).uniform(-1, 1, size=(300, 2))
    np.testing.assert_array_equal(loaded.velocity_batch(Q), m.velocity_batch(Q))


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", "empty"),
        (b"not a model", "not a valid .npz"),
        (b"PK\x03\x04" + b"\0" * 40, "not a valid .npz"),
        (b"\x93NUMPY\x01\x00v\x00{'descr': '|O', 'fortran_order': False, 'shape': ()}", ".npz"),
    ],
    ids=["empty", "text", "zip-magic-only", "bare-npy-object"],
)
def test_raw_bytes(tmp_path, content, match):
    path = tmp_path / "raw.npz"
    path.write_bytes(content)
    expect_format_error(path, match)


def test_missing_file_and_a_directory(tmp_path):
    expect_format_error(tmp_path / "nothing.npz", "cannot read the file")
    expect_format_error(tmp_path, "cannot read the file")


def _meta_cases(meta):
    hp = meta["hyperparameters"]
    orig = meta["original"]
    return [
        ("json", "{not json", "not valid JSON"),
        ("list", [1, 2], "does not describe"),
        ("format", {**meta, "format": "other"}, "does not describe"),
        ("version-99", {**meta, "version": 99}, "format version 99"),
        ("version-str", {**meta, "version": "1"}, "format version '1'"),
        ("version-bool", {**meta, "version": True}, "format version True"),
        ("version-missing", {k: v for k, v in meta.items() if k != "version"}, "version None"),
        ("hp-none", {**meta, "hyperparameters": {**hp, "lengthscale": None}}, "lengthscale"),
        ("hp-extra", {**meta, "hyperparameters": {**hp, "gamma": 1.0}}, "hyperparameters must"),
        ("hp-string", {**meta, "hyperparameters": {**hp, "noise_var": "0.1"}}, "noise_var"),
        ("hp-inf", {**meta, "hyperparameters": {**hp, "signal_var": 1e400}}, "signal_var"),
        ("hp-range", {**meta, "hyperparameters": {**hp, "kappa_floor": -2.0}}, "kappa_floor"),
        ("orig-type", {**meta, "original": {**orig, "type": "Pickled"}}, "unknown dynamical"),
        ("orig-key", {**meta, "original": {"type": "LinearDS"}}, "invalid settings"),
        ("orig-dim", {**meta, "original": {**orig, "attractor": [0.0, 0.0, 0.0]}}, "shape"),
        ("orig-nan", {**meta, "original": {**orig, "attractor": [float("nan"), 0.0]}}, "finite"),
        ("orig-list", {**meta, "original": [1]}, "must be an object"),
    ]


def test_bad_meta_entries(tmp_path, saved):
    _, arrays, meta, _ = saved
    cases = _meta_cases(meta)
    assert len(cases) > 15
    for name, bad_meta, match in cases:
        path = write(tmp_path, arrays, bad_meta, name=f"{name}.npz")
        expect_format_error(path, match)


def test_meta_of_the_wrong_kind(tmp_path, saved):
    _, arrays, _, _ = saved
    expect_format_error(write(tmp_path, {**arrays, "meta": np.zeros(3)}), "0-d unicode")
    obj = {**arrays, "meta": np.array([{"format": "lmds.gpmds"}], dtype=object)}
    path = tmp_path / "obj.npz"
    np.savez(path, **obj)  # an object array, pickled by numpy
    msg = expect_format_error(path, "Python objects")
    assert "pickle" not in msg


@pytest.mark.parametrize(
    "name, change, match",
    [
        ("missing-alpha", lambda a: {k: v for k, v in a.items() if k != "alpha"}, "'alpha'"),
        ("X-3col", lambda a: {**a, "X": np.zeros((len(a["X"]), 3))}, "X has shape"),
        ("X-1d", lambda a: {**a, "X": a["X"].ravel()}, "X must be 2-D"),
        ("L-short", lambda a: {**a, "L": a["L"][:-1]}, "L has shape"),
        ("alpha-T", lambda a: {**a, "alpha": a["alpha"].T}, "alpha has shape"),
        ("Y-rows", lambda a: {**a, "Y": a["Y"][1:]}, "Y has shape"),
        ("X-f32", lambda a: {**a, "X": a["X"].astype(np.float32)}, "float64"),
        ("X-int", lambda a: {**a, "X": a["X"].astype(np.int64)}, "float64"),
        ("z-complex", lambda a: {**a, "z": a["z"].astype(complex)}, "float64"),
        (
            "X-nan",
            lambda a: {
                **a,
                "X": np.where(np.arange(a["X"].size).reshape(a["X"].shape) == 3, np.nan, a["X"]),
            },
            "X holds non-finite",
        ),
        ("alpha-inf", lambda a: {**a, "alpha": a["alpha"] * np.inf}, "alpha holds non-finite"),
        ("Y-nan", lambda a: {**a, "Y": a["Y"] * np.nan}, "Y holds non-finite"),
        ("X-scaled", lambda a: {**a, "X": a["X"] * 1.01}, "not the Cholesky factor"),
        ("L-upper", lambda a: {**a, "L": a["L"] + np.triu(np.ones_like(a["L"]), 1)}, "lower tri"),
        ("L-negdiag", lambda a: {**a, "L": -a["L"]}, "positive diagonal"),
        ("z-scaled", lambda a: {**a, "z": a["z"] * 1.1}, "z does not solve"),
        ("alpha-scaled", lambda a: {**a, "alpha": a["alpha"] * 1.1}, "alpha does not solve"),
    ],
)
def test_bad_arrays(tmp_path, saved, name, change, match):
    _, arrays, _, _ = saved
    path = tmp_path / f"{name}.npz"
    np.savez(path, **change(arrays))
    expect_format_error(path, match)


def test_an_empty_model_round_trips(tmp_path):
    m = GPMDS(LinearDS(np.ones(3)))
    m.save(tmp_path / "e.npz")
    loaded = GPMDS.load(tmp_path / "e.npz")
    assert loaded.n_points == 0 and loaded.dim == 3


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
@example(data=Draws(0))  # an empty file
@example(data=Draws(4))  # the zip signature alone
@example(data=Draws(-22))  # the end-of-central-directory record cut off
@example(data=Draws(-1))  # one byte short
def test_truncated_files(tmp_path, saved, data):
    content = saved[0]
    cut = data.draw(st.integers(0, len(content) - 1))
    path = tmp_path / "cut.npz"
    path.write_bytes(content[:cut])
    expect_format_error(path)


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
@example(data=Draws(0, 0))  # the first bit of the zip signature
@example(data=Draws(40, 7))  # in the first local header's zip64 field
@example(data=Draws(58, 0))  # the first byte of the first entry (the .npy magic)
@example(data=Draws(-1, 7))  # the last bit of the file
def test_flipped_bytes_are_refused_or_harmless(tmp_path, saved, data):
    content, _, _, m = saved
    pos = data.draw(st.integers(0, len(content) - 1))
    bit = data.draw(st.integers(0, 7))
    corrupt = bytearray(content)
    corrupt[pos] ^= 1 << bit
    path = tmp_path / "flip.npz"
    path.write_bytes(bytes(corrupt))
    try:
        loaded = GPMDS.load(path)
    except ModelFormatError as exc:
        assert str(path) in str(exc) and "allow_pickle" not in str(exc)
        return
    # a flip in a field zip does not check (a timestamp, say) leaves the same model
    Q = np.random.default_rng(1).uniform(-1, 1, size=(50, 2))
    np.testing.assert_array_equal(loaded.velocity_batch(Q), m.velocity_batch(Q))
    assert loaded.hyperparameters == m.hyperparameters


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.binary(min_size=0, max_size=2000))
@example(b"")
@example(b"PK\x05\x06" + bytes(18))  # an empty zip archive
@example(b"PK\x03\x04")  # a zip's first signature alone
@example(b"\x93NUMPY\x01\x00")  # a .npy header, not an archive
def test_random_bytes(tmp_path, blob):
    path = tmp_path / "random.npz"
    path.write_bytes(blob)
    expect_format_error(path)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
@example(data=Draws("meta", 0, b""))  # an empty entry
@example(data=Draws("X", 0, b""))
@example(data=Draws("alpha", -1, b"\x00"))  # one byte appended
@example(data=Draws("meta", -1, b"}"))
@example(data=Draws("L", 10, b"\x93NUMPY"))  # a header cut short, then another
@example(data=Draws("z", -1, b""))  # unchanged: it loads
def test_random_bytes_inside_a_valid_archive(tmp_path, saved, data):
    """Each entry replaced by random bytes, the zip itself intact (CRC right)."""
    import zipfile

    content = saved[0]
    src = tmp_path / "src.npz"
    src.write_bytes(content)
    victim = data.draw(st.sampled_from(["meta", "X", "Y", "L", "z", "alpha"]))
    with zipfile.ZipFile(src) as zin:
        entries = {i.filename: zin.read(i) for i in zin.infolist()}
    raw = entries[f"{victim}.npy"]
    keep = data.draw(st.integers(0, len(raw)))
    entries[f"{victim}.npy"] = raw[:keep] + data.draw(st.binary(max_size=200))
    path = tmp_path / "inner.npz"
    with zipfile.ZipFile(path, "w") as zout:
        for name, body in entries.items():
            zout.writestr(name, body)
    try:
        GPMDS.load(path)
    except ModelFormatError as exc:
        assert str(path) in str(exc) and "allow_pickle" not in str(exc)
        return
    assert entries[f"{victim}.npy"] == raw  # only an unchanged entry may load
