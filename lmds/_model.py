"""What every learned model built on an original dynamical system shares.

:class:`OnOriginal` holds the original dynamics f and gives the properties and the
input check that :class:`lmds.GPMDS` and the learners of :mod:`lmds.learners` have in
common (``dim``, ``attractor``, ``original``, the check of training pairs).
"""

from __future__ import annotations

import numpy as np

from lmds._gp import IncrementalGP
from lmds._validation import as_points
from lmds.dynamics import DynamicalSystem
from lmds.exceptions import InvalidInputError


class OnOriginal:
    """Base of a model that reshapes an original dynamics f (call :meth:`_set_original`)."""

    _f: DynamicalSystem
    _dim: int

    def _set_original(self, original: DynamicalSystem) -> None:
        if not isinstance(original, DynamicalSystem):
            raise InvalidInputError(
                f"original must be an lmds DynamicalSystem, got {type(original).__name__}"
            )
        self._f = original
        self._dim = original.dim

    @property
    def dim(self) -> int:
        """State dimension d."""
        return self._dim

    @property
    def attractor(self) -> np.ndarray:
        """x*, shape (d,) [u], the attractor of the original dynamics f."""
        return self._f.attractor

    @property
    def original(self) -> DynamicalSystem:
        """The original dynamics f."""
        return self._f

    def _check_pairs(self, X: np.ndarray, Xdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Training pairs as float arrays of shape (N, d) each: positions, velocities."""
        X = as_points(X, self._dim, "X")
        Xdot = as_points(Xdot, self._dim, "Xdot")
        if X.shape[0] != Xdot.shape[0]:
            raise InvalidInputError(
                "X and Xdot must have the same number of rows, "
                f"got {X.shape[0]} and {Xdot.shape[0]}"
            )
        return X, Xdot


class OnOriginalWithGP(OnOriginal):
    """An :class:`OnOriginal` model whose learned term is an :class:`lmds._gp.IncrementalGP`.

    Subclasses set ``_gp`` (the GP) and ``_r_id`` (the identity radius [u]).
    """

    _gp: IncrementalGP
    _r_id: float

    @property
    def n_points(self) -> int:
        """Number of training points kept."""
        return self._gp.n

    @property
    def locality_radius(self) -> float:
        """Support radius c [u]: the model is f exactly at this distance from all inputs."""
        return self._gp.c

    @property
    def identity_radius(self) -> float:
        """The model is f exactly within this distance [u] of the attractor."""
        return self._r_id
