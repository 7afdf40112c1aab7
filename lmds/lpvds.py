"""LPV-DS: a globally stable dynamical system learned from demonstrations.

Source: N. Figueroa and A. Billard, "A physically-consistent Bayesian non-parametric
mixture model for dynamical system learning", CoRL 2018 (and the authors' MATLAB
toolbox ds-opt). The system is the linear parameter-varying mixture

    xdot = f(x) = sum_k gamma_k(x) A_k (x - x*),

with ``gamma_k(x)`` the posterior of component k of a Gaussian mixture on positions.
With one symmetric positive-definite P such that every ``A_k^T P + P A_k`` is negative
definite, ``V(x) = (x - x*)^T P (x - x*)`` decreases along every trajectory
(``Vdot = sum_k gamma_k (x - x*)^T (A_k^T P + P A_k) (x - x*) < 0`` for x != x*, since
the gamma_k are >= 0 and sum to 1): x* is globally asymptotically stable and there is
no other equilibrium.

:func:`fit_lpvds` learns it in the paper's three steps:

1. **Mixture.** A Gaussian mixture on the positions, fitted by expectation-maximisation
   (the ``gmr`` library, k-means++ start from ``np.random.RandomState(seed)``, oracle
   approximating shrinkage). This is the EM-GMM variant of LPV-DS: the paper's
   physically-consistent GMM (PC-GMM, a Bayesian non-parametric mixture whose
   similarity also uses the velocity directions, sampled by collapsed Gibbs) is a
   refinement of this step and is not implemented here; K is given, not inferred.
2. **Lyapunov matrix P** (the paper's P-QLF, ds-opt's ``learn_wsaqf``), fitted to the
   data's directions before the dynamics: with ``e_i = x_i - x*`` and
   ``psi_i = (P e_i) . xdot_i / (|P e_i| |xdot_i|)`` (the cosine between the gradient of
   V and the demonstrated velocity), minimise ``J(P) = sum_i c(psi_i) / N`` with
   ``c(psi) = psi^2`` for ``psi > 0`` (V grows along the data: penalised) and
   ``c(psi) = -w psi^2`` otherwise, ``w = 1e-4`` (the weight of Khansari-Zadeh and
   Billard's CLF-DM objective that ds-opt uses). J is invariant to the scale of P, so P
   is normalised to ``trace P = d`` with every eigenvalue >= ``p_min_eig`` (ds-opt
   bounds the eigenvalues from below and fixes the trace the same way). This
   non-convex problem is solved by L-BFGS-B (scipy) over a Cholesky parameterisation
   ``P = (1 - p_min_eig) d L L^T / trace(L L^T) + p_min_eig I``, from two deterministic
   starts (the identity and the covariance of the positions about x*), keeping the
   better one. Pairs with zero velocity have no direction and do not enter J.
3. **Dynamics.** With P fixed the rest is convex: minimise the velocity mean squared
   error over the A_k subject to ``A_k^T P + P A_k <= -eps I`` (a semidefinite
   programme, solved by cvxpy with Clarabel or SCS); ``b_k = -A_k x*`` puts the
   equilibrium at x*, so the model is stored in the form ``A_k (x - x*)``.

Normalisation: the fit works on ``(x - x*) / s_x`` and ``xdot / s_v`` with ``s_x`` the
root-mean-square distance of the data to x* [u] and ``s_v`` their root-mean-square speed
[u/s], so the programme is well conditioned whatever the units. P is unchanged by this
scaling, the mixture's means and covariances and the matrices are mapped back
(``A_k = A'_k s_v / s_x``): ``eps`` is therefore dimensionless, the margin in the
normalised problem, and the fitted system satisfies
``A_k^T P + P A_k <= -eps (s_v / s_x) I``. ``reg_covar`` is relative to ``s_x^2``. The
least-squares objective is reduced to its ``(K d) x (K d)`` normal-equation factor before
the programme is built, so the programme's size does not grow with N, and a small ridge
(``1e-8 |A'|^2``, normalised units) makes its solution unique when a component carries
no data.

Subsampling: the EM (the ``gmr`` library's, the one step whose cost matters: about a
second for 4000 planar points and 8 components, against a fraction of that for P and
the programme together) runs on at most ``max_gmm_points`` pairs, evenly spaced in the
given order (``np.linspace(0, N - 1, max_gmm_points)`` rounded to integers); P and the
A_k are fitted to every pair.

Threads: the fit runs with the BLAS libraries limited to one thread (``threadpoolctl``,
restored on return). Its linear algebra is many tiny solves (2 x 2 or 3 x 3 systems with
a few thousand right-hand sides, in the EM), where a multi-threaded BLAS spends more
time synchronising than computing; on a loaded 2-core machine the EM was ten times
slower with the default threads. Other threads of the process see the limit while a
fit runs.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from scipy.linalg import solve_triangular

from lmds import _lpvds_fit as _steps
from lmds._lpvds_fit import (
    P_WEIGHT,
    FitInfo,
    LPVDSFitError,
    lyapunov_eigenvalues,
    min_points,
    p_objective,
)
from lmds._parallel import one_blas_thread
from lmds._validation import as_points, positive_scalar
from lmds.dynamics import DynamicalSystem
from lmds.exceptions import InvalidInputError, ModelFormatError

__all__ = [
    "KIND",
    "LPVDS",
    "P_WEIGHT",
    "SOLVERS",
    "TYPE",
    "FitInfo",
    "LPVDSFitError",
    "fit_lpvds",
    "lyapunov_eigenvalues",
    "min_points",
    "p_objective",
]

#: The ``kind`` (and ``type``) written by :meth:`LPVDS.to_dict`.
KIND = "lpv-ds"
TYPE = "LPVDS"

#: Solvers :func:`fit_lpvds` accepts (cvxpy names).
SOLVERS = ("CLARABEL", "SCS")

_LOG_2PI = math.log(2.0 * math.pi)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _finite_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a numeric array, got {value!r}") from exc
    if a.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise InvalidInputError(f"{name} must be finite")
    return a


class LPVDS(DynamicalSystem):
    """``xdot = sum_k gamma_k(x) A_k (x - x*)``, certified stable by ``V = e^T P e``.

    ``gamma_k(x) = pi_k N(x; mu_k, Sigma_k) / sum_j pi_j N(x; mu_j, Sigma_j)``, computed in
    log space (the largest log term subtracted before the exponential), so it is finite
    and sums to 1 at any finite x, however far from the data. The constructor checks the
    certificate: P symmetric positive definite and every ``A_k^T P + P A_k`` negative
    definite (largest eigenvalue < 0); then V decreases strictly along every trajectory
    and x* is the only equilibrium, globally asymptotically stable. Build one with
    :func:`fit_lpvds` or from :meth:`to_dict` output with :meth:`from_dict`.

    Args:
        attractor: x*, shape (d,) [u].
        priors: mixture weights pi_k, shape (K,), > 0 (scaled to sum to 1 if they
            do not already, to rounding).
        means: mu_k, shape (K, d) [u].
        covariances: Sigma_k, shape (K, d, d) [u^2], symmetric positive definite.
        A: the matrices A_k, shape (K, d, d) [1/s].
        P: the Lyapunov matrix, shape (d, d), symmetric positive definite
            (dimensionless; any positive scale certifies the same system).
    """

    def __init__(
        self,
        attractor: np.ndarray,
        priors: np.ndarray,
        means: np.ndarray,
        covariances: np.ndarray,
        A: np.ndarray,
        P: np.ndarray,
    ) -> None:
        att = np.asarray(attractor, dtype=float)
        if att.ndim != 1 or att.shape[0] < 1 or not np.isfinite(att).all():
            raise InvalidInputError(
                f"attractor must be a finite vector of shape (d,), got shape {np.shape(attractor)}"
            )
        d = att.shape[0]
        pri = np.asarray(priors, dtype=float)
        if pri.ndim != 1 or pri.shape[0] < 1:
            raise InvalidInputError(f"priors must have shape (K,) with K >= 1, got {pri.shape}")
        K = pri.shape[0]
        pri = _finite_array(pri, (K,), "priors")
        if (pri <= 0).any():
            raise InvalidInputError(f"priors must be > 0, got {pri.tolist()}")
        total = float(pri.sum())
        if abs(total - 1.0) > 1e-12:
            pri = pri / total
        mu = _finite_array(means, (K, d), "means")
        cov = _finite_array(covariances, (K, d, d), "covariances")
        A_ = _finite_array(A, (K, d, d), "A")
        P_ = _finite_array(P, (d, d), "P")
        if not np.array_equal(cov, np.swapaxes(cov, 1, 2)):
            raise InvalidInputError("covariances must be symmetric")
        if not np.array_equal(P_, P_.T):
            raise InvalidInputError("P must be symmetric")
        try:
            chol = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError as exc:
            raise InvalidInputError("covariances must be positive definite") from exc
        if np.linalg.eigvalsh(P_).min() <= 0:
            raise InvalidInputError("P must be positive definite (an eigenvalue is <= 0)")
        lyap = lyapunov_eigenvalues(A_, P_)
        if not (lyap < 0).all():
            bad = [int(k) for k in np.flatnonzero(lyap >= 0)]
            raise InvalidInputError(
                "A_k^T P + P A_k must be negative definite for every k (the stability "
                f"certificate); components {bad} have largest eigenvalues "
                f"{lyap[bad].tolist()}"
            )
        self._dim = d
        self._attractor = _readonly(att)
        self._priors = _readonly(pri)
        self._means = _readonly(mu)
        self._covs = _readonly(cov)
        self._A = _readonly(A_)
        self._P = _readonly(P_)
        self._lyap = _readonly(lyap)
        # whitening factors W_k = L_k^-1 (stored transposed, for row vectors), the A_k side
        # by side (E @ AT gives every A_k e at once) and log(pi_k) - log det(2 pi Sigma_k) / 2
        eye = np.eye(d)
        W = np.stack([solve_triangular(L, eye, lower=True) for L in chol])
        self._WT = np.ascontiguousarray(np.swapaxes(W, 1, 2))
        self._AT = np.ascontiguousarray(A_.reshape(K * d, d).T)
        self._logw = (
            np.log(pri)
            - np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
            - 0.5 * d * _LOG_2PI
        )

    # ------------------------------------------------------------------ properties
    @property
    def dim(self) -> int:
        return self._dim

    @property
    def attractor(self) -> np.ndarray:
        return self._attractor

    @property
    def n_components(self) -> int:
        """Number of components K."""
        return int(self._priors.shape[0])

    @property
    def priors(self) -> np.ndarray:
        """Mixture weights pi_k, shape (K,), summing to 1, read-only."""
        return self._priors

    @property
    def means(self) -> np.ndarray:
        """Component means mu_k, shape (K, d) [u], read-only."""
        return self._means

    @property
    def covariances(self) -> np.ndarray:
        """Component covariances Sigma_k, shape (K, d, d) [u^2], read-only."""
        return self._covs

    @property
    def A(self) -> np.ndarray:
        """The matrices A_k, shape (K, d, d) [1/s], read-only."""
        return self._A

    @property
    def b(self) -> np.ndarray:
        """The offsets ``b_k = -A_k x*`` of the form ``A_k x + b_k``, shape (K, d) [u/s]."""
        return _readonly(-(self._A @ self._attractor))

    @property
    def P(self) -> np.ndarray:
        """The Lyapunov matrix P of ``V = (x - x*)^T P (x - x*)``, shape (d, d), read-only."""
        return self._P

    @property
    def lyapunov_margins(self) -> np.ndarray:
        """Largest eigenvalue of ``A_k^T P + P A_k`` per component, shape (K,) [1/s], all < 0."""
        return self._lyap

    # ------------------------------------------------------------------ evaluation
    def responsibilities(self, X: np.ndarray) -> np.ndarray:
        """The mixing weights gamma_k(x), shape (N, K), rows summing to 1.

        Args:
            X: positions, shape (N, d) [u].
        """
        return self._gamma(as_points(X, self._dim))

    def _gamma(self, X: np.ndarray) -> np.ndarray:
        """gamma at checked points, shape (N, K), through (K, N) arrays."""
        return self._gamma_kn(X).T

    def _gamma_kn(self, X: np.ndarray) -> np.ndarray:
        Z = (X[None, :, :] - self._means[:, None, :]) @ self._WT  # (K, N, d): W_k (x - mu_k)
        logp = self._logw[:, None] - 0.5 * np.sum(Z * Z, axis=2)
        logp -= logp.max(axis=0)
        g = np.exp(logp)
        return g / g.sum(axis=0)

    def _velocity(self, x: np.ndarray) -> np.ndarray:
        return self._velocity_batch(x[None, :])[0]

    def _velocity_batch(self, X: np.ndarray) -> np.ndarray:
        n = X.shape[0]
        AE = ((X - self._attractor) @ self._AT).reshape(n, -1, self._dim)  # (N, K, d)
        return np.einsum("kn,nki->ni", self._gamma_kn(X), AE)

    def lyapunov(self, X: np.ndarray) -> np.ndarray:
        """``V(x) = (x - x*)^T P (x - x*)``, shape (N,) [u^2], at positions X of shape (N, d)."""
        E = as_points(X, self._dim) - self._attractor
        return np.einsum("ni,ij,nj->n", E, self._P, E)

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        """A JSON-able description; :meth:`from_dict` rebuilds the system bit for bit."""
        return {
            "type": TYPE,
            "kind": KIND,
            "attractor": self._attractor.tolist(),
            "priors": self._priors.tolist(),
            "means": self._means.tolist(),
            "covariances": self._covs.tolist(),
            "A": self._A.tolist(),
            "P": self._P.tolist(),
        }

    @classmethod
    def from_dict(cls, spec: dict[str, Any]) -> LPVDS:
        """Rebuild a system from :meth:`to_dict` output.

        Raises:
            ModelFormatError: not an LPV-DS description, a missing entry, or values that
                do not form a certified LPV-DS (the message says which).
        """
        if not isinstance(spec, dict):
            raise ModelFormatError(f"an LPV-DS description must be a dict, got {type(spec)}")
        if spec.get("kind", KIND) != KIND or spec.get("type", TYPE) != TYPE:
            raise ModelFormatError(
                f"not an LPV-DS description: kind {spec.get('kind')!r}, type "
                f"{spec.get('type')!r} (expected {KIND!r}, {TYPE!r})"
            )
        keys = ("attractor", "priors", "means", "covariances", "A", "P")
        missing = [k for k in keys if k not in spec]
        if missing:
            raise ModelFormatError(f"LPV-DS description lacks {missing}")
        try:
            return cls(*(spec[k] for k in keys))
        except InvalidInputError as exc:
            raise ModelFormatError(f"invalid LPV-DS description: {exc}") from exc

    def __repr__(self) -> str:
        return (
            f"LPVDS(dim={self._dim}, n_components={self.n_components}, "
            f"attractor={self._attractor.tolist()})"
        )


def _check_int(value: Any, name: str, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(f"{name} must be an integer, got {value!r}")
    if value < lo:
        raise InvalidInputError(f"{name} must be >= {lo}, got {value}")
    return int(value)


def fit_lpvds(
    X: np.ndarray,
    Xdot: np.ndarray,
    attractor: np.ndarray,
    *,
    n_components: int = 8,
    seed: int = 0,
    eps: float = 1e-3,
    solver: str = "CLARABEL",
    reg_covar: float = 1e-3,
    n_iter: int = 100,
    p_min_eig: float = 0.05,
    max_gmm_points: int = 1000,
    attractor_tol: float = 1e-6,
) -> tuple[LPVDS, FitInfo]:
    """Fit an LPV-DS to position/velocity pairs (EM-GMM, then P, then the SDP in A_k).

    See the module docstring for the three steps, the normalisation and the
    subsampling. The result is deterministic given the data and the settings.

    Args:
        X: positions, shape (N, d) [u].
        Xdot: velocities at X, shape (N, d) [u/s].
        attractor: x*, shape (d,) [u].
        n_components: components K, >= 1; needs N >= K (d + 1) (:func:`min_points`).
        seed: seed of the EM's k-means++ start, >= 0.
        eps: margin of ``A_k^T P + P A_k <= -eps I`` in the normalised problem, > 0
            (dimensionless; ``eps s_v / s_x`` [1/s] in the caller's units).
        solver: ``"CLARABEL"`` or ``"SCS"`` (cvxpy's names).
        reg_covar: added to the diagonal of every covariance, relative to ``s_x^2``, > 0.
        n_iter: maximum EM iterations, >= 1.
        p_min_eig: lower bound of P's eigenvalues, P normalised to trace d, in (0, 1).
        max_gmm_points: most pairs the EM runs on (evenly subsampled beyond),
            >= K (d + 1).
        attractor_tol: pairs with ``|x - x*| <= attractor_tol`` [u] are refused, >= 0.

    Returns:
        The fitted :class:`LPVDS` and a :class:`FitInfo`.

    Raises:
        InvalidInputError: bad shapes, non-finite values, too few pairs, pairs at the
            attractor, zero velocities everywhere, settings out of range.
        LearnerLoadError: cvxpy (or the chosen solver) is not installed.
        LPVDSFitError: the solver fails or returns a solution that does not satisfy
            the stability constraints.
    """
    att = np.asarray(attractor, dtype=float)
    if att.ndim != 1 or att.shape[0] < 1 or not np.isfinite(att).all():
        raise InvalidInputError(
            f"attractor must be a finite vector of shape (d,), got shape {np.shape(attractor)}"
        )
    d = att.shape[0]
    X = as_points(X, d, "X")
    Xdot = as_points(Xdot, d, "Xdot")
    if X.shape[0] != Xdot.shape[0]:
        raise InvalidInputError(
            f"X and Xdot must have the same number of rows, got {X.shape[0]} and {Xdot.shape[0]}"
        )
    K = _check_int(n_components, "n_components", 1)
    seed = _check_int(seed, "seed", 0)
    n_iter = _check_int(n_iter, "n_iter", 1)
    need = min_points(K, d)
    max_gmm_points = _check_int(max_gmm_points, "max_gmm_points", need)
    eps = positive_scalar(eps, "eps")
    reg = positive_scalar(reg_covar, "reg_covar")
    tol = positive_scalar(attractor_tol, "attractor_tol", allow_zero=True)
    p_min_eig = positive_scalar(p_min_eig, "p_min_eig")
    if p_min_eig >= 1.0:
        raise InvalidInputError(f"p_min_eig must be in (0, 1), got {p_min_eig}")
    if solver not in SOLVERS:
        raise InvalidInputError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
    n = X.shape[0]
    if n < need:
        raise InvalidInputError(
            f"too few pairs: {K} components in {d}-D need at least {need} (K (d + 1)), got {n}"
        )
    dist = np.linalg.norm(X - att, axis=1)
    at = np.flatnonzero(dist <= tol)
    if at.size:
        raise InvalidInputError(
            f"{at.size} pairs lie within attractor_tol={tol} of the attractor (first: row "
            f"{int(at[0])}); drop them: V's gradient has no direction there"
        )
    if not np.any(Xdot):
        raise InvalidInputError("Xdot is zero everywhere: there is no motion to fit")

    E = X - att
    s_x = float(np.sqrt(np.mean(np.sum(E * E, axis=1))))
    s_v = float(np.sqrt(np.mean(np.sum(Xdot * Xdot, axis=1))))
    En = E / s_x
    Vn = Xdot / s_v
    sub = np.arange(n)
    if n > max_gmm_points:
        sub = np.unique(np.rint(np.linspace(0, n - 1, max_gmm_points)).astype(np.intp))
    with one_blas_thread():
        t0 = time.perf_counter()
        priors, means_n, covs_n = _steps.fit_gmm(En[sub], K, seed, reg, n_iter)
        t1 = time.perf_counter()
        P, J = _steps.fit_p(En, Vn, p_min_eig)
        t2 = time.perf_counter()
        # the mixture in normalised coordinates gives the same gamma as the mapped-back one
        G = _steps.gamma(En, priors, means_n, covs_n)
        An, status = _steps.fit_a(En, Vn, G, P, eps, solver)
        t3 = time.perf_counter()

    covs = (s_x * s_x) * covs_n
    model = LPVDS(
        att,
        priors,
        att + s_x * means_n,
        0.5 * (covs + np.swapaxes(covs, 1, 2)),
        An * (s_v / s_x),
        P,
    )
    info = FitInfo(
        n_points=n,
        n_gmm_points=int(sub.size),
        n_components=model.n_components,
        position_scale=s_x,
        speed_scale=s_v,
        p_objective=J,
        p_violations=int(np.sum(np.einsum("ni,ij,nj->n", E, P, Xdot) > 0)),
        solver=solver,
        solver_status=status,
        velocity_mse=float(np.mean((model._velocity_batch(X) - Xdot) ** 2)),
        max_lyapunov_eigenvalue=float(model.lyapunov_margins.max()),
        time_gmm=t1 - t0,
        time_p=t2 - t1,
        time_sdp=t3 - t2,
    )
    return model, info
