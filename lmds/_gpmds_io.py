"""Saving and loading :class:`lmds.GPMDS` models (the ``.npz`` format, version 1).

:func:`save` writes the original dynamics, the settings and the exact state (training
data, Cholesky factor, weights) atomically, so :func:`load` reproduces the model bit
for bit. :func:`load` parses the archive without pickle and checks every entry; each
failed check raises :class:`lmds.exceptions.ModelFormatError` naming the file and the
problem. The public API is :meth:`lmds.GPMDS.save` and :meth:`lmds.GPMDS.load`.
"""

from __future__ import annotations

import io
import json
import math
import os
import zipfile
from collections.abc import Callable, Sequence
from tokenize import TokenError
from typing import TYPE_CHECKING, Any

import numpy as np

from lmds._io import atomic_write_bytes
from lmds.dynamics import ds_from_dict
from lmds.exceptions import LMDSError, ModelFormatError

if TYPE_CHECKING:
    from lmds.gpmds import GPMDS

#: Version of the file format written by :meth:`lmds.GPMDS.save`.
FORMAT_VERSION = 1
FORMAT_NAME = "lmds.gpmds"

#: Largest entry :func:`load` reads [bytes] (a 16k-point factor), against zip bombs.
_MAX_ENTRY_BYTES = 2**31

_ENTRIES = ("meta", "X", "Y", "L", "z", "alpha")

_Bad = Callable[[str], ModelFormatError]


def save(model: GPMDS, path: str | os.PathLike[str]) -> None:
    """Write ``model`` to ``path`` (.npz, format version 1), atomically."""
    gp = model._gp
    n = gp.n
    meta = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "original": model.original.to_dict(),
        "hyperparameters": model.hyperparameters.to_dict(),
    }
    buf = io.BytesIO()
    np.savez(
        buf,
        meta=np.array(json.dumps(meta)),
        X=gp.X[:n],
        Y=gp.Y[:n],
        L=gp.L[:n, :n],
        z=gp.z[:n],
        alpha=gp.alpha,
    )
    atomic_write_bytes(path, buf.getvalue())


def load(cls: type[GPMDS], path: str | os.PathLike[str], fields: Sequence[str]) -> GPMDS:
    """Read a model written by :func:`save` (see :meth:`lmds.GPMDS.load` for the checks).

    Args:
        cls: the model class, called with the original dynamics and the settings.
        path: the .npz file.
        fields: the names of the settings (``GPMDSSettings.names()``).

    Returns:
        The model, bit for bit as saved.
    """
    where = os.fspath(path)

    def bad(problem: str) -> ModelFormatError:
        return ModelFormatError(f"cannot load GP-MDS model {where}: {problem}")

    arrays = _read_archive(path, bad)
    meta = arrays.pop("meta")
    try:
        meta = json.loads(meta)
    except ValueError as exc:
        raise bad(f"the meta entry is not valid JSON ({exc})") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise bad(f"the meta entry does not describe a {FORMAT_NAME!r} model")
    version = meta.get("version")
    if type(version) is not int or version != FORMAT_VERSION:
        raise bad(f"format version {version!r}; this library reads version {FORMAT_VERSION}")
    hp = meta.get("hyperparameters")
    names = set(fields)
    if not isinstance(hp, dict) or set(hp) != names:
        raise bad(f"hyperparameters must be an object with the keys {sorted(names)}")
    for key, value in hp.items():
        if value is not None and (type(value) not in (int, float) or not math.isfinite(value)):
            raise bad(f"hyperparameter {key} must be a finite number, got {value!r}")
    spec = meta.get("original")
    if not isinstance(spec, dict):
        raise bad("the original dynamics entry must be an object")
    try:
        model = cls(ds_from_dict(spec), **hp)
    except (LMDSError, KeyError, TypeError, ValueError) as exc:
        raise bad(f"invalid settings or original dynamics ({type(exc).__name__}: {exc})") from exc
    X, Y, L, z, alpha = (arrays[k] for k in ("X", "Y", "L", "z", "alpha"))
    if X.ndim != 2:
        raise bad(f"X must be 2-D, got shape {X.shape}")
    n, d, q = X.shape[0], model.dim, model._gp.q
    shapes = {"X": (n, d), "Y": (n, q), "L": (n, n), "z": (n, q), "alpha": (n, q)}
    for name, shape in shapes.items():
        if arrays[name].shape != shape:
            raise bad(f"{name} has shape {arrays[name].shape}, expected {shape}")
        if not np.isfinite(arrays[name]).all():
            raise bad(f"{name} holds non-finite values")
    _check_factor(model, X, Y, L, z, alpha, bad)
    model._gp.set_state(X, Y, L, z, alpha)
    return model


def _read_archive(path: str | os.PathLike[str], bad: _Bad) -> dict[str, Any]:
    """The entries of the archive at ``path``, read by :func:`_read_npy`."""
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise bad(f"cannot read the file ({exc.strerror or exc})") from exc
    if not data:
        raise bad("the file is empty")
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            return {name: _read_npy(zf, name, bad) for name in _ENTRIES}
    except ModelFormatError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError) as exc:
        raise bad(f"not a valid .npz (zip) archive, or truncated or corrupted ({exc})") from exc
    except (OSError, ValueError, RuntimeError, NotImplementedError) as exc:
        raise bad(f"unreadable archive ({type(exc).__name__}: {exc})") from exc


def _read_npy(zf: zipfile.ZipFile, name: str, bad: _Bad) -> Any:
    """One entry of a saved model: a float64 array, or the string of ``meta``; no pickle."""
    try:
        info = zf.getinfo(f"{name}.npy")
    except KeyError:
        raise bad(f"the entry {name!r} is missing") from None
    if info.file_size > _MAX_ENTRY_BYTES:
        raise bad(f"the entry {name!r} declares {info.file_size} bytes, too large")
    raw = zf.read(info)  # checks the CRC
    fh = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f"unsupported .npy version {version}")
    except (ValueError, SyntaxError, TokenError, TypeError, MemoryError) as exc:
        # numpy parses the header with ast/tokenize: a corrupted one raises any of these
        raise bad(f"the entry {name!r} has no valid .npy header ({exc!r})") from exc
    if dtype.hasobject:
        raise bad(f"the entry {name!r} holds Python objects (dtype {dtype}); not read")
    if name == "meta":
        if dtype.kind != "U" or shape != ():
            raise bad(f"the entry 'meta' must be a 0-d unicode string, got {dtype} {shape}")
    elif dtype.kind != "f" or dtype.itemsize != 8:
        raise bad(f"the entry {name!r} must be float64, got dtype {dtype}")
    count = math.prod(shape)
    body = raw[fh.tell() :]
    if len(body) != count * dtype.itemsize:
        raise bad(
            f"the entry {name!r} holds {len(body)} data bytes, expected "
            f"{count * dtype.itemsize} for shape {shape}"
        )
    arr = np.frombuffer(body, dtype=dtype, count=count)
    if name == "meta":
        return str(arr[0]) if count else ""
    order = "F" if fortran else "C"
    return np.ascontiguousarray(arr.reshape(shape, order=order).astype("=f8"))


def _check_factor(
    model: GPMDS,
    X: np.ndarray,
    Y: np.ndarray,
    L: np.ndarray,
    z: np.ndarray,
    alpha: np.ndarray,
    bad: _Bad,
) -> None:
    """The loaded state must be the model of its data: L L^T = K + s_n^2 I, L z = Y, L^T a = z."""
    n = X.shape[0]
    if n == 0:
        return
    if np.any(np.triu(L, 1)) or not (np.diag(L) > 0).all():
        raise bad("L is not lower triangular with a positive diagonal")
    hp = model.hyperparameters
    scale = hp.signal_var + hp.noise_var
    K = model._gp.kernel_matrix(X, X)
    K[np.diag_indices(n)] = scale
    tol = 1e-8 * scale
    if np.abs(L @ L.T - K).max() > tol:
        raise bad("L is not the Cholesky factor of the kernel matrix of X")
    if np.abs(L @ z - Y).max() > 1e-8 * (1.0 + np.abs(L) @ np.abs(z)).max():
        raise bad("z does not solve L z = Y")
    if np.abs(L.T @ alpha - z).max() > 1e-8 * (1.0 + np.abs(L.T) @ np.abs(alpha)).max():
        raise bad("alpha does not solve L^T alpha = z")
