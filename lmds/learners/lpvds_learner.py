"""LPV-DS re-fitted on all data (learner ``lpv-ds``).

Source: N. Figueroa and A. Billard, "A physically-consistent Bayesian non-parametric
mixture model for dynamical system learning", CoRL 2018, in the EM-GMM variant that
:func:`lmds.lpvds.fit_lpvds` implements (the mixture on positions by EM, the Lyapunov
matrix P from the data's directions, then the convex programme in the A_k).

Like the ``gmr`` learner, this is batch re-learning: every call of
:meth:`LPVDSLearner.add_demonstration` stores its valid pairs and re-fits the whole
model on every pair seen so far (demonstrations and corrections). A pair is valid when
``|x - x*| > min_attractor_distance`` (the last samples of a demonstration sit on x*
and carry no direction for V); the others are dropped and not counted. The fit is
deterministic given the data and ``seed``. With no data, fewer than ``d + 1`` valid
pairs, or only pairs at rest, the learner returns f(x); with fewer than
``n_components (d + 1)`` pairs it fits ``N // (d + 1)`` components.

Stability: GLOBAL, by construction, once fitted. The fitted system is
``sum_k gamma_k(x) A_k (x - x*)`` with ``A_k^T P + P A_k`` negative definite for one
symmetric positive-definite P, so ``V = (x - x*)^T P (x - x*)`` decreases along every
trajectory: x* (f's attractor) is globally asymptotically stable and there is no
spurious attractor. The price is expressiveness: a motion whose demonstrations move
away from x* in every quadratic metric (V would have to grow along them) cannot be
reproduced, and f itself is forgotten once data arrive.
"""

from __future__ import annotations

import numpy as np

from lmds._model import OnOriginalRefitted
from lmds._validation import positive_scalar
from lmds.dynamics import DynamicalSystem
from lmds.exceptions import InvalidInputError
from lmds.lpvds import SOLVERS, fit_lpvds


class LPVDSLearner(OnOriginalRefitted):
    """xdot = LPV-DS(x), re-fitted on every valid pair seen after each ``add_demonstration``.

    Args:
        original: the original dynamics f: its attractor is the fitted system's x*, and
            f is the answer before there are enough data.
        n_components: Gaussian components K (fewer while there are fewer than
            K (d + 1) pairs).
        seed: seed of the EM initialisation (k-means++).
        eps: stability margin of the programme, dimensionless (see
            :func:`lmds.lpvds.fit_lpvds`).
        reg_covar: added to the covariances' diagonals, relative to the squared RMS
            distance of the data to x*.
        n_iter: maximum EM iterations per fit.
        max_gmm_points: most pairs the EM runs on (evenly subsampled beyond).
        min_attractor_distance: pairs with ``|x - x*|`` at or below this [u], >= 0, are
            dropped.
        solver: ``"CLARABEL"`` or ``"SCS"``.
    """

    def __init__(
        self,
        original: DynamicalSystem,
        *,
        n_components: int = 8,
        seed: int = 0,
        eps: float = 1e-3,
        reg_covar: float = 1e-3,
        n_iter: int = 100,
        max_gmm_points: int = 1000,
        min_attractor_distance: float = 1e-3,
        solver: str = "CLARABEL",
    ) -> None:
        self._set_original(original)
        for name, v, lo in (
            ("n_components", n_components, 1),
            ("n_iter", n_iter, 1),
            ("seed", seed, 0),
            ("max_gmm_points", max_gmm_points, 1),
        ):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise InvalidInputError(f"{name} must be an integer, got {v!r}")
            if v < lo:
                raise InvalidInputError(f"{name} must be >= {lo}, got {v}")
        if max_gmm_points < n_components * (self._dim + 1):
            raise InvalidInputError(
                f"max_gmm_points must be >= n_components (d + 1) = "
                f"{n_components * (self._dim + 1)}, got {max_gmm_points}"
            )
        if solver not in SOLVERS:
            raise InvalidInputError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        self._K = int(n_components)
        self._seed = int(seed)
        self._eps = positive_scalar(eps, "eps")
        self._reg = positive_scalar(reg_covar, "reg_covar")
        self._n_iter = int(n_iter)
        self._max_gmm = int(max_gmm_points)
        self._attractor_tol = positive_scalar(
            min_attractor_distance, "min_attractor_distance", allow_zero=True
        )
        self._solver = solver
        self._init_pairs()

    def _fit(self) -> None:
        K = min(self._K, len(self._X) // (self._dim + 1))
        if K < 1 or not np.any(self._V):
            return  # too few pairs, or no motion yet: f until there is
        self._model, self._info = fit_lpvds(
            self._X,
            self._V,
            self.attractor,
            n_components=K,
            seed=self._seed,
            eps=self._eps,
            solver=self._solver,
            reg_covar=self._reg,
            n_iter=self._n_iter,
            max_gmm_points=self._max_gmm,
            attractor_tol=self._attractor_tol,
        )

    def __repr__(self) -> str:
        return (
            f"LPVDSLearner(original={self._f!r}, n_points={self.n_points}, "
            f"n_components={self.n_components})"
        )
