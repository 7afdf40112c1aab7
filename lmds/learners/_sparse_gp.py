"""An incremental GP regressor with a compactly supported kernel (for :mod:`additive_gp`).

The kernel is Wendland's ``k(r) = s (1 - r/c)_+^m (m r/c + 1)``, ``m = floor(d/2) + 3``,
with the support ``c = l sqrt(m (m + 1))`` fixed by the lengthscale l exactly as in
:class:`lmds.GPMDS` (same curvature at r = 0 as a squared-exponential kernel of
lengthscale l). The posterior mean is exactly 0 at distance >= c from every input.
Points are appended one at a time by a rank-one update of the Cholesky factor of
``K + noise_var I`` (O(N^2) per point); the in-order sparse selection uses the same
bookkeeping as :meth:`lmds.GPMDS.add_demonstration` (the triangular solves of all
candidates against the kept points, updated in O(C) per kept point).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_triangular

_QUERY_CHUNK = 512


class SparseGP:
    """Zero-mean GP posterior mean with q outputs sharing one Wendland kernel.

    Args:
        dim: input dimension d.
        n_outputs: output dimension q.
        lengthscale: l [u] (support c ~ 4.47 l in 2-D and 3-D).
        signal_var: sigma_f^2 [output units^2].
        noise_var: sigma_n^2 [output units^2].
    """

    def __init__(
        self, dim: int, n_outputs: int, lengthscale: float, signal_var: float, noise_var: float
    ) -> None:
        self.dim = dim
        self.q = n_outputs
        self.m = dim // 2 + 3
        self.sf2 = signal_var
        self.sn2 = noise_var
        self.c = lengthscale * math.sqrt(self.m * (self.m + 1))
        self.n = 0
        cap = 64
        self.X = np.empty((cap, dim))
        self.Y = np.empty((cap, n_outputs))
        self.L = np.zeros((cap, cap))
        self.z = np.empty((cap, n_outputs))
        self.sqn = np.empty(cap)
        self.alpha_s = np.zeros((0, n_outputs))

    # ------------------------------------------------------------------ kernel
    def _wendland(self, r2: np.ndarray) -> np.ndarray:
        """Kernel values divided by sigma_f^2, from squared distances (any shape)."""
        t = 1.0 - np.sqrt(np.maximum(r2, 0.0)) / self.c
        np.maximum(t, 0.0, out=t)
        return t**self.m * (self.m * (1.0 - t) + 1.0)

    def kernel(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """k(A, B), shape (len(A), len(B))."""
        r2 = (
            np.einsum("ij,ij->i", A, A)[:, None]
            + np.einsum("ij,ij->i", B, B)[None, :]
            - 2.0 * (A @ B.T)
        )
        return self.sf2 * self._wendland(r2)

    # ------------------------------------------------------------------ training
    def _grow(self) -> None:
        cap = 2 * self.X.shape[0]
        n = self.n
        for name in ("X", "Y", "z"):
            old = getattr(self, name)
            new = np.empty((cap, old.shape[1]))
            new[:n] = old[:n]
            setattr(self, name, new)
        L = np.zeros((cap, cap))
        L[:n, :n] = self.L[:n, :n]
        self.L = L
        sqn = np.empty(cap)
        sqn[:n] = self.sqn[:n]
        self.sqn = sqn

    def _append(self, x: np.ndarray, y: np.ndarray, lv: np.ndarray) -> tuple[float, np.ndarray]:
        """Rank-one Cholesky append of (x, y); ``lv = L^-1 k(X_kept, x)``."""
        n = self.n
        if n == self.X.shape[0]:
            self._grow()
        d2 = self.sf2 + self.sn2 - float(lv @ lv)
        diag = math.sqrt(max(d2, 1e-12 * self.sn2))
        self.X[n] = x
        self.sqn[n] = float(x @ x)
        self.Y[n] = y
        self.L[n, :n] = lv
        self.L[n, n] = diag
        self.z[n] = (y - lv @ self.z[:n]) / diag
        self.n = n + 1
        return diag, self.z[n]

    def add_selected(self, Xc: np.ndarray, Yc: np.ndarray, tol: float | None) -> int:
        """Append candidates in order, keeping one when the current mean misses it.

        A candidate is kept when the Euclidean norm of (prediction - target)
        exceeds ``tol``; ``tol=None`` keeps every candidate. The first candidate of
        an empty model is always kept.

        Args:
            Xc: candidate inputs, shape (C, d).
            Yc: their targets, shape (C, q).
            tol: selection threshold [output units], or None.

        Returns:
            The number kept.
        """
        C = len(Xc)
        if C == 0:
            return 0
        n0 = self.n
        W = np.empty((n0 + C, C))
        if n0:
            K0 = self.kernel(self.X[:n0], Xc)
            W[:n0] = solve_triangular(self.L[:n0, :n0], K0, lower=True, check_finite=False)
            preds = W[:n0].T @ self.z[:n0]
        else:
            preds = np.zeros((C, self.q))
        kept = 0
        start = 0
        while start < C:
            if self.n == 0 or tol is None:
                j = start
            else:
                e = preds[start:] - Yc[start:]
                bad = np.sqrt(np.einsum("ij,ij->i", e, e)) > tol
                if not bad.any():
                    break
                j = start + int(np.argmax(bad))
            n = self.n
            lv = W[:n, j].copy()
            diag, znew = self._append(Xc[j], Yc[j], lv)
            kept += 1
            if j + 1 < C:
                rest = slice(j + 1, C)
                r2 = np.sum((Xc[rest] - Xc[j]) ** 2, axis=1)
                wnew = (self.sf2 * self._wendland(r2) - lv @ W[:n, rest]) / diag
                W[n, rest] = wnew
                preds[rest] += wnew[:, None] * znew[None, :]
            start = j + 1
        self._update_alpha()
        return kept

    def _update_alpha(self) -> None:
        n = self.n
        alpha = solve_triangular(
            self.L[:n, :n], self.z[:n], lower=True, trans="T", check_finite=False
        )
        self.alpha_s = np.ascontiguousarray(alpha * self.sf2)

    # ------------------------------------------------------------------ queries
    def mean(self, x: np.ndarray) -> np.ndarray:
        """Posterior mean at one input, shape (q,); exactly 0 beyond the support."""
        n = self.n
        if n == 0:
            return np.zeros(self.q)
        r2 = self.sqn[:n] - 2.0 * (self.X[:n] @ x) + float(x @ x)
        return self._wendland(r2) @ self.alpha_s

    def mean_batch(self, X: np.ndarray) -> np.ndarray:
        """Posterior mean at inputs X, shape (N, d) -> (N, q)."""
        out = np.zeros((len(X), self.q))
        n = self.n
        if n:
            Xn, sqn = self.X[:n], self.sqn[:n]
            for s in range(0, len(X), _QUERY_CHUNK):
                Q = X[s : s + _QUERY_CHUNK]
                r2 = sqn[None, :] - 2.0 * (Q @ Xn.T) + np.einsum("ij,ij->i", Q, Q)[:, None]
                out[s : s + _QUERY_CHUNK] = self._wendland(r2) @ self.alpha_s
        return out
