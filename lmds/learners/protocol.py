"""What an incremental learner of a dynamical system must offer: :class:`Learner`.

The incremental teaching loop and the LASA benchmark use a learner only through
the members of :class:`Learner`. Units are the caller's: positions in [u],
velocities in [u/s] (normalised units on LASA, metres and m/s on the arm tasks).

Two capabilities are optional. Callers detect them with ``isinstance`` on the
runtime-checkable protocols below (a check of the members' presence, not of
their signatures) and skip what a learner does not offer:

- :class:`SupportsParameters`: ``parameters(x)``, the learner's internal
  quantities at one point, for logging (GP-MDS: theta and kappa);
- :class:`SupportsSave`: ``save(path)`` and a ``load(path)`` class method.
"""

from __future__ import annotations

import os
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Learner(Protocol):
    """An incremental learner of a dynamical system ``xdot = g(x)`` on R^d.

    It starts from an original system f (given to its factory, see
    :func:`lmds.learners.make`) and reshapes it from demonstrations and
    corrections, given as position/velocity pairs. Queries never change the model.

    :class:`lmds.GPMDS` satisfies this protocol unchanged.
    """

    @property
    def dim(self) -> int:
        """State dimension d."""
        ...

    @property
    def attractor(self) -> np.ndarray:
        """The target x*, shape (d,) [u] (the attractor of the original system)."""
        ...

    @property
    def n_points(self) -> int:
        """Number of training pairs the learner keeps (0 for a learner that keeps none)."""
        ...

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """The learned velocity g(x), shape (d,) [u/s], at one position x of shape (d,) [u]."""
        ...

    def velocity_batch(self, X: np.ndarray) -> np.ndarray:
        """The learned velocities g(X), shape (N, d) [u/s], at positions X, shape (N, d) [u].

        Row i equals ``velocity(X[i])`` (up to floating-point rounding).
        """
        ...

    def add_demonstration(self, X: np.ndarray, Xdot: np.ndarray) -> int:
        """Learn from a demonstration or correction.

        Args:
            X: positions, shape (N, d) [u], in the order they were visited.
            Xdot: the demonstrated velocities at X, shape (N, d) [u/s].

        Returns:
            The number of pairs the learner kept (after its own data selection,
            if it has one); ``n_points`` grows by exactly this number.
        """
        ...


@runtime_checkable
class SupportsParameters(Protocol):
    """Optional: the learner's internal quantities at one point, for logging."""

    def parameters(self, x: np.ndarray) -> Any:
        """Quantities at one position x, shape (d,) [u]; a NamedTuple or dataclass of arrays."""
        ...


@runtime_checkable
class SupportsSave(Protocol):
    """Optional: persistence. ``type(learner).load(path)`` rebuilds what ``save`` wrote."""

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the learner to ``path``, atomically."""
        ...

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Any:
        """Read a learner written by :meth:`save`."""
        ...
