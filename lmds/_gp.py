"""The incremental GP core of :class:`lmds.GPMDS` and the ``additive-gp`` learner.

A zero-mean GP posterior mean with q outputs sharing one kernel, Wendland's compactly
supported, positive definite ``k(r) = s (1 - r/c)_+^m (m r/c + 1)`` with
``m = floor(d/2) + 3`` and the support ``c = l sqrt(m (m + 1))`` (the curvature at
r = 0 of a squared-exponential kernel of lengthscale l; ``c = sqrt(20) l`` in 2-D/3-D).

- Squared distances are summed from coordinate differences axis by axis, never in the
  cancelling form ``|x|^2 + |xi|^2 - 2 x.xi``: the relative error is a few ulp of the
  distance itself, however far the points are from the origin. The kernel is exactly
  0 where ``1 - r/c <= (d + 8) eps``, which covers that rounding, so the mean is
  exactly 0 at distance >= c from every input.
- Points are appended one at a time by a rank-one update of the Cholesky factor of
  ``K + noise_var I`` (O(N^2) per point). The in-order sparse selection keeps the
  triangular solves of all candidates against the kept points and updates them in
  O(C) per kept point, so its decisions are those of the one-at-a-time selection.
- A query costs O(N d) and never changes the model. Its weighted sum
  ``sum_j k(x, x_j) alpha_j`` is taken in the order the points were kept, one addition
  after another (:func:`weighted_sum`), and the weights are solved from ``L^T alpha = z``
  by a back substitution in a fixed order (:meth:`IncrementalGP.update_alpha`). So a
  query's value does not depend on how many points share its call (a batch row equals
  the one-point query bit for bit), and when new points are appended whose kernel values
  against every kept point are exactly 0, the earlier weights and the mean at every
  input whose kernel values against the new points are 0 keep every bit (BLAS's and
  LAPACK's blocked sums group their terms by the length of the vector, so a longer
  vector of the same non-zero terms could round differently). That covers the weights
  this code solved: a model saved by an earlier version keeps its loaded weights until
  its next update, which solves them again. What is not covered: the new points' own
  ``z`` and the selection's predictions (``W^T z``) still take BLAS sums over vectors
  that include the earlier points' zeros, so which new points are kept, and their
  weights, may differ in the last bits from learning the new points alone.

The arrays are over-allocated (capacity doubling); the first :attr:`IncrementalGP.n`
rows are the data.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.linalg import cho_factor, solve_triangular

from lmds._validation import positive_scalar

_QUERY_CHUNK = 512
_DENSE_SUM = 192  # up to this many points, weighted_sum multiplies every weight
_SPARSE_BATCH = 0.2  # a batch with fewer non-zero kernel values sums only those

_EPS = float(np.finfo(float).eps)

#: ``mispredicted(preds, targets) -> bool array``: which candidates the model misses.
Selector = Callable[[np.ndarray, np.ndarray], np.ndarray]


class IncrementalGP:
    """Zero-mean GP posterior mean with q outputs sharing one Wendland kernel.

    Args:
        dim: input dimension d.
        n_outputs: output dimension q.
        lengthscale: l [input units] (support c ~ 4.47 l in 2-D and 3-D).
        signal_var: sigma_f^2 [output units^2].
        noise_var: sigma_n^2 [output units^2].

    Attributes:
        n: number of points kept; X[:n] (n, d), Y[:n] (n, q) their inputs and targets,
            L[:n, :n] the Cholesky factor of ``K + noise_var I``, z[:n] = L^-1 Y,
            alpha (n, q) the weights ``(K + noise_var I)^-1 Y`` and
            ``alpha_s = sigma_f^2 alpha`` (for the kernel without sigma_f^2).
    """

    def __init__(
        self, dim: int, n_outputs: int, lengthscale: float, signal_var: float, noise_var: float
    ) -> None:
        self.dim = dim
        self.q = n_outputs
        self.m = dim // 2 + 3
        self.set_kernel(lengthscale, signal_var, noise_var)
        cap = 64
        self.n = 0
        self.X = np.empty((cap, dim))
        self.Y = np.empty((cap, n_outputs))
        self.L = np.zeros((cap, cap))
        self.z = np.empty((cap, n_outputs))
        self.Xt = np.empty((dim, cap))  # X transposed: one contiguous row per axis
        self.alpha = np.zeros((0, n_outputs))
        self.alpha_s = self.alpha

    def set_kernel(self, lengthscale: float, signal_var: float, noise_var: float) -> None:
        """Set l, sigma_f^2, sigma_n^2 (checked > 0); does not refactorise (see refactorise)."""
        self.lengthscale = positive_scalar(lengthscale, "lengthscale")
        self.sf2 = positive_scalar(signal_var, "signal_var")
        self.sn2 = positive_scalar(noise_var, "noise_var")
        self.c = self.lengthscale * math.sqrt(self.m * (self.m + 1))
        self.inv_c = 1.0 / self.c
        self.t_cut = (self.dim + 8) * _EPS

    # ------------------------------------------------------------------ kernel
    def wendland(self, r2: np.ndarray) -> np.ndarray:
        """Wendland kernel values divided by sigma_f^2, from squared distances (overwritten)."""
        t = np.sqrt(r2, out=r2)
        t *= -self.inv_c
        t += 1.0
        # t = (1 - r/c)_+, and exactly 0 within the rounding margin of the support edge
        # (np.where, not t *= mask: a squared distance that overflows gives t = -inf,
        # and -inf * 0 is NaN)
        t = np.where(t > self.t_cut, t, 0.0)
        m = self.m
        k = t * -m
        k += m + 1.0  # m r/c + 1
        tm = t * t
        if m == 4:
            tm *= tm
        else:
            for _ in range(m - 2):
                tm *= t
        k *= tm
        return k

    def kernel_from_r2(self, r2: np.ndarray) -> np.ndarray:
        """Wendland kernel values from squared distances (any shape; r2 is overwritten)."""
        k = self.wendland(r2)
        k *= self.sf2
        return k

    def kernel_matrix(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """k(A, B), shape (len(A), len(B)), for inputs of shapes (N, d) and (M, d)."""
        return self.kernel_from_r2(sqdist(A, np.ascontiguousarray(B.T)))

    def sqdist_point(self, x: np.ndarray) -> np.ndarray:
        """Squared distances from x, shape (d,), to the kept inputs, shape (n,).

        The same operations in the same order as :func:`sqdist` (so the single-point
        and the batch queries agree bit for bit).
        """
        n = self.n
        Xt = self.Xt
        xs = x.tolist()
        r2 = Xt[0, :n] - xs[0]
        r2 *= r2
        for j in range(1, self.dim):
            dj = Xt[j, :n] - xs[j]
            dj *= dj
            r2 += dj
        return r2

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
        Xt = np.empty((self.dim, cap))
        Xt[:, :n] = self.Xt[:, :n]
        self.Xt = Xt

    def _append(self, x: np.ndarray, y: np.ndarray, lv: np.ndarray) -> tuple[float, np.ndarray]:
        """Rank-one Cholesky append of (x, y); ``lv = L^-1 k(x)`` over the kept points."""
        n = self.n
        if n == self.X.shape[0]:
            self._grow()
        d2 = self.sf2 + self.sn2 - float(lv @ lv)
        diag = math.sqrt(max(d2, 1e-12 * self.sn2))
        self.X[n] = x
        self.Xt[:, n] = x
        self.Y[n] = y
        self.L[n, :n] = lv
        self.L[n, n] = diag
        self.z[n] = (y - lv @ self.z[:n]) / diag
        self.n = n + 1
        return diag, self.z[n]

    def add_selected(self, Xc: np.ndarray, Yc: np.ndarray, mispredicted: Selector | None) -> int:
        """Append candidates in order, keeping one when the current mean misses it.

        The first candidate of an empty model is always kept; ``mispredicted=None``
        keeps every candidate. The weights are updated once, at the end.

        Args:
            Xc: candidate inputs, shape (C, d).
            Yc: their targets, shape (C, q).
            mispredicted: given the current means at the remaining candidates and their
                targets (both shape (k, q)), which of them the model misses (bool, (k,)).

        Returns:
            The number kept.
        """
        C = len(Xc)
        if C == 0:
            return 0
        n0 = self.n
        # W[r, c] = (L^-1 k(X_kept, x_c))[r]: the triangular solves of every candidate
        # against the kept points. Appending a point adds one row to W and leaves
        # the others unchanged, so the predictions of the remaining candidates
        # (W^T z) are updated in O(C) per kept point, and a skipped point costs
        # nothing: the decisions are those of the one-at-a-time selection.
        W = np.empty((n0 + C, C))
        if n0:
            K0 = self.kernel_matrix(self.X[:n0], Xc)
            W[:n0] = solve_triangular(self.L[:n0, :n0], K0, lower=True, check_finite=False)
            preds = W[:n0].T @ self.z[:n0]
        else:
            preds = np.zeros((C, self.q))
        kept = 0
        start = 0
        while start < C:
            if self.n == 0 or mispredicted is None:
                j = start
            else:
                bad = mispredicted(preds[start:], Yc[start:])
                if not bad.any():
                    break
                j = start + int(np.argmax(bad))
            n = self.n
            lv = W[:n, j].copy()
            diag, znew = self._append(Xc[j], Yc[j], lv)
            kept += 1
            rest = slice(j + 1, C)
            if j + 1 < C:
                r2 = sqdist(Xc[rest], Xc[j][:, None])[:, 0]
                wnew = (self.kernel_from_r2(r2) - lv @ W[:n, rest]) / diag
                W[n, rest] = wnew
                preds[rest] += wnew[:, None] * znew[None, :]
            start = j + 1
        if kept:
            self.update_alpha()
        return kept

    def add_all(self, X: np.ndarray, Y: np.ndarray) -> None:
        """Append every pair, one triangular solve each, then update the weights.

        Args:
            X: inputs, shape (N, d).
            Y: targets, shape (N, q).
        """
        for x, y in zip(X, Y, strict=True):
            n = self.n
            if n == 0:
                lv = np.empty(0)
            else:
                kx = self.kernel_from_r2(self.sqdist_point(x))
                lv = solve_triangular(self.L[:n, :n], kx, lower=True, check_finite=False)
            self._append(x, y, lv)
        self.update_alpha()

    def clear(self) -> None:
        """Forget all points (the mean is 0 everywhere)."""
        self.n = 0
        self.update_alpha()

    def update_alpha(self) -> None:
        """Recompute the weights from L and z."""
        n = self.n
        if n == 0:
            self.alpha = np.zeros((0, self.q))
            self.alpha_s = self.alpha
            return
        # Weights of the posterior mean, with sigma_f^2 kept inside the kernel: the back
        # substitution of L^T alpha = z, column by column from the last point. Each
        # w[k] receives its products in the order i = n-1, ..., k+1: a later point whose
        # row of L is 0 on the earlier columns (kernel 0 against every earlier point)
        # subtracts an exact 0, and the earlier points' products follow in the order
        # they had before it came, so their weights keep their values bit for bit.
        L = self.L
        w = self.z[:n].copy()
        alpha = np.empty((n, self.q))
        for i in range(n - 1, -1, -1):
            a = w[i] / L[i, i]
            alpha[i] = a
            if i:
                w[:i] -= L[i, :i, None] * a
        alpha += 0.0  # a weight of -0.0 reads +0.0, whichever zero the last step subtracted
        self.alpha = alpha
        self.alpha_s = self.alpha * self.sf2  # for queries with the unscaled kernel

    def refactorise(self) -> None:
        """Factorise the kept points afresh (after a kernel change)."""
        n = self.n
        Xn = self.X[:n]
        K = self.kernel_matrix(Xn, Xn)
        K[np.diag_indices(n)] = self.sf2 + self.sn2
        L, _ = cho_factor(K, lower=True, check_finite=False)
        self.L[:n, :n] = np.tril(L)
        self.z[:n] = solve_triangular(self.L[:n, :n], self.Y[:n], lower=True)
        self.update_alpha()

    def set_state(
        self, X: np.ndarray, Y: np.ndarray, L: np.ndarray, z: np.ndarray, alpha: np.ndarray
    ) -> None:
        """Install a saved state (shapes (n, d), (n, q), (n, n), (n, q), (n, q)) as it is."""
        n = X.shape[0]
        cap = max(64, n)
        self.X = np.empty((cap, self.dim))
        self.Y = np.empty((cap, self.q))
        self.z = np.empty((cap, self.q))
        self.L = np.zeros((cap, cap))
        self.X[:n], self.Y[:n], self.z[:n], self.L[:n, :n] = X, Y, z, L
        self.Xt = np.empty((self.dim, cap))
        self.Xt[:, :n] = X.T
        self.alpha = np.ascontiguousarray(alpha)
        self.alpha_s = self.alpha * self.sf2
        self.n = n

    # ------------------------------------------------------------------ queries
    def mean(self, x: np.ndarray) -> np.ndarray:
        """Posterior mean at one input x, shape (d,) -> (q,); exactly 0 beyond the support."""
        if self.n == 0:
            return np.zeros(self.q)
        return weighted_sum(self.wendland(self.sqdist_point(x)), self.alpha_s)

    def mean_batch(self, X: np.ndarray) -> np.ndarray:
        """Posterior mean at inputs X, shape (N, d) -> (N, q), in chunks of 512 rows."""
        N = X.shape[0]
        out = np.zeros((N, self.q))
        n = self.n
        if n:
            Xt = self.Xt[:, :n]
            for s in range(0, N, _QUERY_CHUNK):
                r2 = sqdist(X[s : s + _QUERY_CHUNK], Xt)
                out[s : s + _QUERY_CHUNK] = weighted_sum(self.wendland(r2), self.alpha_s)
        return out


def weighted_sum(k: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """``k @ alpha`` summed point after point in index order, for one query or many.

    Args:
        k: kernel values, shape (n,) for one query or (N, n) for N queries.
        alpha: weights, shape (n, q).

    Returns:
        Shape (q,) or (N, q): each output is the running sum
        ``((0 + k_0 a_0) + k_1 a_1) + ...`` of one IEEE product per point, so row r of
        a batch equals ``weighted_sum(k[r], alpha)`` bit for bit, and points with
        k == 0 change nothing, wherever they are and however many there are (the one
        query skips them beyond 192 points; adding 0.0 at the end turns a sum of -0.0
        into the +0.0 of the running sum from 0). For finite weights: a batch row
        multiplies every weight, so an infinite one would give NaN where the one query
        skipped it (a model's weights are finite: its data are checked).
    """
    if k.shape[-1] == 0:
        return np.zeros(k.shape[:-1] + alpha.shape[1:])
    if k.ndim == 1:
        n = k.shape[0]
        if n <= _DENSE_SUM:  # every product: fewer numpy calls than picking the non-zero
            s = alpha.T * k
            np.add.accumulate(s, axis=1, out=s)
            out = s[:, -1]
        else:
            nz = np.flatnonzero(k)
            if nz.size == 0:
                return np.zeros(alpha.shape[1])
            s = alpha[nz]
            s *= k[nz, None]
            np.add.accumulate(s, axis=0, out=s)
            out = s[-1]
    elif np.count_nonzero(k) > _SPARSE_BATCH * k.size:  # every product, per output
        out = np.empty((k.shape[0], alpha.shape[1]))
        for j in range(alpha.shape[1]):
            s = k * alpha[:, j]
            np.add.accumulate(s, axis=1, out=s)
            out[:, j] = s[:, -1]
    else:
        # each row's non-zero products, in index order, left-aligned in (N, m, q) with
        # zeros after them (a running sum ends where it would without them)
        rows, cols = np.nonzero(k)
        N = k.shape[0]
        if rows.size == 0:
            return np.zeros((N, alpha.shape[1]))
        counts = np.bincount(rows, minlength=N)
        first = np.cumsum(counts) - counts
        pos = np.arange(rows.size) - first[rows]
        s = np.zeros((N, int(counts.max()), alpha.shape[1]))
        s[rows, pos] = alpha[cols] * k[rows, cols][:, None]
        np.add.accumulate(s, axis=1, out=s)
        out = s[:, -1]
    out += 0.0
    return out


def sqdist(A: np.ndarray, Bt: np.ndarray) -> np.ndarray:
    """Squared distances between the rows of A, shape (N, d), and the columns of Bt, (d, M).

    Summed from coordinate differences axis by axis, never in the expanded form
    |a|^2 + |b|^2 - 2 a.b: the relative error is a few ulp of the distance itself,
    however far the points are from the origin.
    """
    r2 = np.subtract.outer(A[:, 0], Bt[0])
    r2 *= r2
    for j in range(1, A.shape[1]):
        dj = np.subtract.outer(A[:, j], Bt[j])
        dj *= dj
        r2 += dj
    return r2
