"""The simple baselines: GP-MDS without data selection, and the original DS alone."""

from __future__ import annotations

from typing import Any

import numpy as np

from lmds._model import OnOriginal
from lmds.dynamics import DynamicalSystem
from lmds.exceptions import InvalidInputError
from lmds.gpmds import GPMDS
from lmds.settings import GPMDSSettings


class DenseGPMDS(GPMDS):
    """GP-MDS keeping every valid pair: no sparse selection (learner ``gpmds-dense``).

    Source: GP-MDS (K. Kronander, S. M. Khansari-Zadeh, A. Billard, "Incremental
    motion learning with locally modulated dynamical systems", Robotics and
    Autonomous Systems 70, 2015) with its sparse selection switched off: the
    ablation that shows what the selection buys in points, time and accuracy.

    It is :class:`lmds.GPMDS` with ``angle_tol = speed_tol = 0``: the in-order
    selection then keeps every pair whose targets the model does not already
    predict exactly, which in floating point is every valid pair (pairs with a
    direction, at least ``min_attractor_distance`` from x*); the targets keep the
    end-anchored 2-D unwrapping of :meth:`GPMDS.add_demonstration`. The only pairs
    it can skip are ones the model already predicts to the last bit (in practice,
    targets exactly 0 beyond the support of every kept point).

    Stability: that of GP-MDS, by construction (no spurious attractor, M == I near
    x* and far from the data); the cost is N growing with every pair seen, so the
    O(N^2) appends and O(N) queries grow with the data, not with its novelty.

    Args:
        original: the original dynamics f.
        settings: the :class:`lmds.GPMDSSettings` (default: its defaults); its
            ``angle_tol`` and ``speed_tol`` are set to 0.
        **overrides: fields of ``settings`` to change; ``angle_tol`` and ``speed_tol``
            are fixed at 0 (accepted so that :meth:`GPMDS.load` can rebuild the model):
            any other value raises InvalidInputError.
    """

    def __init__(
        self,
        original: DynamicalSystem,
        settings: GPMDSSettings | None = None,
        **overrides: Any,
    ) -> None:
        angle_tol = overrides.pop("angle_tol", 0.0)
        speed_tol = overrides.pop("speed_tol", 0.0)
        if angle_tol != 0.0 or speed_tol != 0.0:
            raise InvalidInputError(
                "gpmds-dense keeps every pair: angle_tol and speed_tol are fixed at 0, "
                f"got {angle_tol} and {speed_tol} (use the gpmds learner to select)"
            )
        super().__init__(original, settings, **overrides, angle_tol=0.0, speed_tol=0.0)


class NoLearning(OnOriginal):
    """The original dynamics alone, learning nothing (learner ``none``).

    ``velocity`` is f's; :meth:`add_demonstration` checks its input and keeps no
    pair. Stability: that of f (for :class:`lmds.LinearDS`, globally asymptotically
    stable at x*).

    Args:
        original: the original dynamics f.
    """

    def __init__(self, original: DynamicalSystem) -> None:
        self._set_original(original)

    @property
    def n_points(self) -> int:
        """Always 0."""
        return 0

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """f(x), shape (d,) [u/s], at x of shape (d,) [u]."""
        return self._f.velocity(x)

    def velocity_batch(self, X: np.ndarray) -> np.ndarray:
        """f(X), shape (N, d) [u/s], at X of shape (N, d) [u]."""
        return self._f.velocity_batch(X)

    def add_demonstration(self, X: np.ndarray, Xdot: np.ndarray) -> int:
        """Check the pairs (shapes (N, d), [u] and [u/s]) and keep none: returns 0."""
        self._check_pairs(X, Xdot)
        return 0

    def __repr__(self) -> str:
        return f"NoLearning({self._f!r})"
