"""Gaussian mixtures by expectation-maximisation, with a fallback for degenerate data.

Shared by the ``gmr`` learner (a mixture on (x, xdot)) and LPV-DS (a mixture on x):
EM by the ``gmr`` library (A. Fabisch, PyPI ``gmr``), k-means++ start and oracle
approximating shrinkage of the covariances, deterministic given the seed.
"""

from __future__ import annotations

import numpy as np

from lmds.exceptions import LearnerLoadError

__all__ = ["em_mixture"]


def em_mixture(
    Z: np.ndarray, K: int, seed: int, n_iter: int, who: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A K-component mixture of the rows of Z, shape (N, D).

    EM can fail on degenerate data (a singular covariance) or leave no finite component:
    then fewer components are tried, down to the closed-form single Gaussian (a zero
    covariance for a single row). Each EM starts from ``np.random.RandomState(seed)``.

    Args:
        Z: the samples, shape (N, D).
        K: the most components (>= 1).
        seed: the seed of each EM's initialisation.
        n_iter: maximum EM iterations.
        who: what needs the mixture, for the error when ``gmr`` is missing.

    Returns:
        priors (K',), means (K', D), covariances (K', D, D), K' <= K.

    Raises:
        LearnerLoadError: the ``gmr`` package is not installed.
    """
    try:
        import gmr  # noqa: F401  (checked here, used in _em)
    except ImportError as exc:  # a dependency, but absent after `pip install --no-deps`
        raise LearnerLoadError(
            f"{who} needs the 'gmr' package (PyPI gmr>=2.0,<3): pip install gmr"
        ) from exc
    n, D = Z.shape
    for k in range(K, 1, -1) if n >= 3 else ():
        fitted = _em(Z, k, seed, n_iter)
        if fitted is not None:
            return fitted
    means = Z.mean(axis=0, keepdims=True)
    covs = np.cov(Z.T, bias=True).reshape(1, D, D) if n > 1 else np.zeros((1, D, D))
    return np.ones(1), means, covs


def _em(Z: np.ndarray, k: int, seed: int, n_iter: int) -> tuple[np.ndarray, ...] | None:
    """EM with ``k`` components; None if it fails or leaves no finite component."""
    from gmr import GMM

    gmm = GMM(n_components=k, random_state=np.random.RandomState(seed))
    try:
        with np.errstate(all="ignore"):
            gmm.from_samples(
                Z, n_iter=n_iter, init_params="kmeans++", oracle_approximating_shrinkage=True
            )
    except (ValueError, np.linalg.LinAlgError):  # NaN from a singular covariance
        return None
    priors, means, covs = gmm.priors, gmm.means, gmm.covariances
    ok = np.isfinite(priors) & np.isfinite(means).all(1) & np.isfinite(covs).all((1, 2))
    ok &= priors > 0
    if not ok.any():
        return None
    return priors[ok] / priors[ok].sum(), means[ok], covs[ok]
