"""Input checks shared by the library (shape, dtype, finiteness)."""

from __future__ import annotations

import math

import numpy as np

from lmds.exceptions import InvalidInputError


def as_point(x: object, dim: int, name: str = "x") -> np.ndarray:
    """Return ``x`` as a finite float array of shape (dim,), or raise InvalidInputError."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (dim,):
        # fast path for the control loop: x @ x is finite iff every entry is (barring
        # overflow of huge entries, which falls through to the full check)
        if math.isfinite(x @ x):
            return x
    a = np.asarray(x, dtype=float)
    if a.shape != (dim,):
        raise InvalidInputError(f"{name} must have shape ({dim},), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise InvalidInputError(f"{name} must be finite, got {a!r}")
    return a


def as_points(X: object, dim: int, name: str = "X") -> np.ndarray:
    """Return ``X`` as a finite float array of shape (N, dim), or raise InvalidInputError."""
    a = np.asarray(X, dtype=float)
    if a.ndim != 2 or a.shape[1] != dim:
        raise InvalidInputError(f"{name} must have shape (N, {dim}), got shape {a.shape}")
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise InvalidInputError(f"{name} must be finite; first bad entry at index {tuple(bad)}")
    return a


def positive_scalar(value: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite positive float, or raise InvalidInputError."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidInputError(f"{name} must be finite and {bound}, got {value!r}")
    return v
