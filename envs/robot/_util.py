"""Small helpers of the robot layer's hot paths."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["as_index", "norm3"]


def as_index(ids: np.ndarray) -> slice | np.ndarray:
    """A slice when ``ids`` are consecutive (indexing then gives views), else ``ids``."""
    if ids.size and np.all(np.diff(ids) == 1):
        return slice(int(ids[0]), int(ids[-1]) + 1)
    return ids


def norm3(x: np.ndarray) -> float:
    """Euclidean norm of a (3,) vector, as a float."""
    return math.sqrt(float(x @ x))
