"""SEDS re-fitted on all data (learner ``seds``): stable batch re-learning.

Source: S. M. Khansari-Zadeh and A. Billard, "Learning stable nonlinear dynamical
systems with Gaussian mixture models", IEEE T-RO 27(5), 2011; the model and the fit
are :mod:`lmds.seds`. This is the batch re-learning that LMDS avoids: every call of
:meth:`SEDSLearner.add_demonstration` stores its valid pairs and re-fits SEDS from
scratch (EM, then the constrained optimisation) on every pair seen so far. The fit is
deterministic given ``seed``, so the model depends only on the data and the settings.

Pairs kept: every pair except those with ``|x - x*| <= ATTRACTOR_TOL`` (1e-6 [u],
:data:`lmds.seds.ATTRACTOR_TOL`), which SEDS cannot use (every component predicts zero
at x*); they are dropped silently and not counted. Until the kept pairs number
``n_components (2 d + 1)`` (:func:`lmds.seds.min_points`) and include a non-zero
velocity, the learner keeps them and returns f(x).

Stability: GUARANTEED once fitted (every ``A_k + A_k^T`` negative definite: x* is the
only equilibrium and attracts every start). The fitted field replaces f everywhere:
away from the data it follows the nearest components' linear laws, not f.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lmds._model import OnOriginalRefitted
from lmds._validation import as_point, positive_scalar
from lmds.dynamics import DynamicalSystem
from lmds.exceptions import InvalidInputError
from lmds.seds import (
    ATTRACTOR_TOL,
    OBJECTIVES,
    _int_at_least,
    fit_seds,
    min_points,
)


class SEDSParameters(NamedTuple):
    """The mixture at one point.

    Attributes:
        responsibilities: h_k(x), shape (K,), summing to 1 (shape (0,) before a fit).
    """

    responsibilities: np.ndarray


class SEDSLearner(OnOriginalRefitted):
    """xdot = SEDS(x), re-fitted on every pair kept after each ``add_demonstration``.

    :attr:`attractor` is f's, and the attractor every fit is constrained to.

    Args:
        original: the original dynamics f, used only until the first fit.
        n_components: Gaussian components K (>= 1).
        objective: ``"mse"`` (the paper's velocity error) or ``"likelihood"``.
        seed: seed of the EM initialisation (>= 0).
        max_iter: maximum L-BFGS-B iterations per fit (>= 1).
        tol: L-BFGS-B's relative reduction tolerance (> 0).
        reg_covar: added to the covariances' diagonals, in the fit's normalised units.
        stability_margin: ``A_k + A_k^T <= -2 stability_margin I`` in normalised units;
            0.1 (the fitter's default is 1e-3): at 1e-3 the fit leaves slow regions off the
            data (|xdot| below 1e-3 u/s far from x*), where LASA rollouts stop short
            (Multi_Models_3: 2 of 36 OOD starts) and an arm stalls; the same margin as a
            SEDS original (:data:`lmds.originals.FIT_DEFAULTS`).

    Raises:
        InvalidInputError: a setting is out of range.
    """

    def __init__(
        self,
        original: DynamicalSystem,
        *,
        n_components: int = 6,
        objective: str = "mse",
        seed: int = 0,
        max_iter: int = 500,
        tol: float = 1e-9,
        reg_covar: float = 1e-4,
        stability_margin: float = 0.1,
    ) -> None:
        self._set_original(original)
        if objective not in OBJECTIVES:
            raise InvalidInputError(
                f"unknown objective {objective!r}; valid: {', '.join(OBJECTIVES)}"
            )
        self._settings = {
            "n_components": _int_at_least(n_components, "n_components", 1),
            "objective": objective,
            "seed": _int_at_least(seed, "seed", 0),
            "max_iter": _int_at_least(max_iter, "max_iter", 1),
            "tol": positive_scalar(tol, "tol"),
            "reg_covar": positive_scalar(reg_covar, "reg_covar"),
            "stability_margin": positive_scalar(stability_margin, "stability_margin"),
        }
        self._attractor_tol = ATTRACTOR_TOL
        self._init_pairs()

    def _fit(self) -> None:
        """Re-fit SEDS on every pair kept, once there are enough and one moves."""
        enough = self.n_points >= min_points(self._settings["n_components"], self._dim)
        if enough and np.any(self._V):
            self._model, self._info = fit_seds(
                self._X, self._V, self.attractor, attractor_tol=ATTRACTOR_TOL, **self._settings
            )

    def parameters(self, x: np.ndarray) -> SEDSParameters:
        """The responsibilities h_k at one point x, shape (d,) [u]."""
        x = as_point(x, self._dim)
        if self._model is None:
            return SEDSParameters(np.zeros(0))
        return SEDSParameters(self._model._h(x[None])[0])

    def __repr__(self) -> str:
        return (
            f"SEDSLearner(original={self._f!r}, n_points={self.n_points}, "
            f"n_components={self.n_components})"
        )
