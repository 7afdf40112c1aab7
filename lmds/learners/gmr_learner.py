"""Gaussian mixture regression re-fitted on all data (learner ``gmr``).

Source: GMR as the batch learner of a motion policy, S. Calinon, F. Guenter and
A. Billard, "On learning, representing and generalizing a task in a humanoid robot",
IEEE T-SMC B 37(2), 2007 (and Cohn, Ghahramani, Jordan 1996 for the regression). The
mixture of the joint density p(x, xdot) is fitted by expectation-maximisation with
the ``gmr`` library (A. Fabisch, PyPI ``gmr``; k-means++ initialisation and oracle
approximating shrinkage of the covariances); the regression
``xdot = E[xdot | x] = sum_k h_k(x) (mu_v,k + S_vx,k S_xx,k^-1 (x - mu_x,k))`` is then
evaluated in closed form from the fitted parameters.

This is the batch re-learning that LMDS avoids: every call of
:meth:`GMRLearner.add_demonstration` stores all its valid pairs and re-fits the whole
mixture on every pair seen so far (demonstrations and corrections). The fit is
deterministic given ``seed`` (a fresh ``np.random.RandomState(seed)`` per fit, so
the model depends only on the data and the settings). With no data the learner
returns f(x).

Stability: NONE. The regression ignores f once fitted; far from the data it tends
to the velocity mean of the nearest component (not zero), so rollouts can miss or
leave the target, and it may have spurious attractors anywhere.
"""

from __future__ import annotations

import numpy as np

from lmds._mixture import em_mixture
from lmds._model import OnOriginal
from lmds._validation import as_point, as_points, positive_scalar
from lmds.dynamics import DynamicalSystem
from lmds.exceptions import InvalidInputError


class GMRLearner(OnOriginal):
    """xdot = GMR(x), re-fitted on every pair seen after each ``add_demonstration``.

    :attr:`attractor` is f's, not necessarily an attractor of the fitted regression.

    Args:
        original: the original dynamics f, used only before any data arrives.
        n_components: number of Gaussian components K (fewer while there are
            fewer than K pairs).
        seed: seed of the EM initialisation (k-means++).
        reg_covar: added to the diagonal of every fitted covariance
            [u^2 and (u/s)^2], for well-conditioned regressions.
        n_iter: maximum EM iterations per fit.
    """

    def __init__(
        self,
        original: DynamicalSystem,
        *,
        n_components: int = 8,
        seed: int = 0,
        reg_covar: float = 1e-5,
        n_iter: int = 100,
    ) -> None:
        self._set_original(original)
        for name, v in (("n_components", n_components), ("n_iter", n_iter), ("seed", seed)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise InvalidInputError(f"{name} must be an integer, got {v!r}")
        if n_components < 1 or n_iter < 1:
            raise InvalidInputError(
                f"n_components and n_iter must be >= 1, got {n_components} and {n_iter}"
            )
        if seed < 0:
            raise InvalidInputError(f"seed must be >= 0, got {seed}")
        self._K = int(n_components)
        self._seed = int(seed)
        self._reg = positive_scalar(reg_covar, "reg_covar")
        self._n_iter = int(n_iter)
        self._Z = np.empty((0, 2 * self._dim))
        self._fitted = False

    @property
    def n_points(self) -> int:
        """Number of pairs stored (every valid pair seen)."""
        return len(self._Z)

    @property
    def n_components(self) -> int:
        """Number of components of the current fit (0 before any data)."""
        return len(self._priors) if self._fitted else 0

    def add_demonstration(self, X: np.ndarray, Xdot: np.ndarray) -> int:
        """Store all pairs and re-fit the mixture on every pair seen so far.

        Args:
            X: positions, shape (N, d) [u].
            Xdot: velocities, shape (N, d) [u/s].

        Returns:
            N, the number of pairs stored (every pair is kept).
        """
        X, Xdot = self._check_pairs(X, Xdot)
        if len(X) == 0:
            return 0
        self._Z = np.concatenate([self._Z, np.hstack([X, Xdot])])
        self._fit()
        return len(X)

    def _fit(self) -> None:
        Z = self._Z
        d = self._dim
        K = min(self._K, len(np.unique(Z, axis=0)))
        priors, means, covs = em_mixture(Z, K, self._seed, self._n_iter, "the gmr learner")
        covs = covs + self._reg * np.eye(2 * d)[None]
        Sxx, Svx = covs[:, :d, :d], covs[:, d:, :d]
        Lxx = np.linalg.cholesky(Sxx)
        inv = np.linalg.inv(Sxx)
        self._priors = priors
        self._mx = means[:, :d].copy()
        self._mv = means[:, d:].copy()
        self._Sinv = inv
        self._A = Svx @ inv  # (K, d, d): regression matrices
        # log(pi_k) - log det(2 pi Sxx_k) / 2
        self._logw = np.log(priors) - np.log(np.diagonal(Lxx, axis1=1, axis2=2)).sum(1)
        self._logw -= 0.5 * d * np.log(2 * np.pi)
        self._fitted = True

    def _predict(self, X: np.ndarray) -> np.ndarray:
        E = X[:, None, :] - self._mx[None]  # (N, K, d)
        quad = np.einsum("nki,kij,nkj->nk", E, self._Sinv, E)
        logp = self._logw[None] - 0.5 * quad
        logp -= logp.max(axis=1, keepdims=True)
        w = np.exp(logp)
        w /= w.sum(axis=1, keepdims=True)
        V = self._mv[None] + np.einsum("kij,nkj->nki", self._A, E)
        return np.einsum("nk,nki->ni", w, V)

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """GMR(x), shape (d,) [u/s] (f(x) before any data), at x of shape (d,) [u]."""
        x = as_point(x, self._dim)
        if not self._fitted:
            return self._f._velocity(x)
        return self._predict(x[None])[0]

    def velocity_batch(self, X: np.ndarray) -> np.ndarray:
        """GMR(X), shape (N, d) [u/s], at positions X of shape (N, d) [u]."""
        X = as_points(X, self._dim)
        if not self._fitted:
            return self._f._velocity_batch(X)
        return self._predict(X)

    def __repr__(self) -> str:
        return (
            f"GMRLearner(original={self._f!r}, n_points={self.n_points}, "
            f"n_components={self.n_components})"
        )
