"""What every learned model built on an original dynamical system shares.

:class:`OnOriginal` holds the original dynamics f and gives the properties and the
input check that :class:`lmds.GPMDS` and the learners of :mod:`lmds.learners` have in
common (``dim``, ``attractor``, ``original``, the check of training pairs).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from lmds._gp import IncrementalGP
from lmds._validation import as_point, as_points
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


class OnOriginalRefitted(OnOriginal):
    """An :class:`OnOriginal` learner that stores every pair away from x* and re-fits a
    whole dynamical system on all of them after each ``add_demonstration`` (SEDS, LPV-DS):
    the batch re-learning LMDS is compared with. Before the first fit it answers f.

    Subclasses call :meth:`_init_pairs`, set ``_attractor_tol`` (pairs with
    ``|x - x*|`` at or below it [u] are dropped) and implement :meth:`_fit`, which sets
    ``_model`` and ``_info`` from ``_X`` and ``_V`` (or leaves them while there are too
    few pairs).
    """

    _attractor_tol: float
    _model: Any
    _info: Any
    _fit: Callable[[], None]

    def _init_pairs(self) -> None:
        self._X = np.empty((0, self._dim))
        self._V = np.empty((0, self._dim))
        self._model = None
        self._info = None

    @property
    def n_points(self) -> int:
        """Number of pairs kept (every pair seen, less those at the attractor)."""
        return len(self._X)

    @property
    def model(self) -> Any:
        """The current fit (an :class:`lmds.DynamicalSystem`), or None before the first."""
        return self._model

    @property
    def fit_info(self) -> Any:
        """What the last fit did (iterations, objective, wall time, ...), or None."""
        return self._info

    @property
    def n_components(self) -> int:
        """Components of the current fit (0 before the first)."""
        return 0 if self._model is None else self._model.n_components

    def add_demonstration(self, X: np.ndarray, Xdot: np.ndarray) -> int:
        """Keep the pairs farther than ``_attractor_tol`` from x* and re-fit on every pair
        kept so far.

        Args:
            X: positions, shape (N, d) [u].
            Xdot: velocities, shape (N, d) [u/s].

        Returns:
            The number of pairs kept.
        """
        X, Xdot = self._check_pairs(X, Xdot)
        keep = np.linalg.norm(X - self.attractor, axis=1) > self._attractor_tol
        if not keep.any():
            return 0
        self._X = np.concatenate([self._X, X[keep]])
        self._V = np.concatenate([self._V, Xdot[keep]])
        self._fit()
        return int(keep.sum())

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """The fit's velocity, shape (d,) [u/s] (f's before a fit), at x, shape (d,) [u]."""
        x = as_point(x, self._dim)
        if self._model is None:
            return self._f._velocity(x)
        return self._model._velocity(x)

    def velocity_batch(self, X: np.ndarray) -> np.ndarray:
        """The fit's velocities, shape (N, d) [u/s], at positions X, shape (N, d) [u]."""
        X = as_points(X, self._dim)
        if self._model is None:
            return self._f._velocity_batch(X)
        return self._model._velocity_batch(X)
