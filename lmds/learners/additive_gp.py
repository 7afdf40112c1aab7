"""Reshaping by an additive GP term: ``xdot = f(x) + b(x) h(x)`` (learner ``additive-gp``).

Source: the additive reshaping of a stable dynamical system used in incremental
skill learning, M. Saveriano and D. Lee, "Incremental skill learning of stable
dynamical systems", IROS 2018 (and Kronander, Khansari-Zadeh, Billard, IROS 2015,
for the locally active, compactly supported GP). This is an implementation of that
family for this benchmark, not the authors' code.

- h is the posterior mean of a zero-mean GP (one output per state dimension,
  one shared kernel) trained on the velocity residuals ``r = xdot - f(x)``.
- The kernel is Wendland's compactly supported kernel, the one of :class:`lmds.GPMDS`
  (support ``c = sqrt(20) l`` in 2-D/3-D): h(x) == 0 exactly at distance
  >= :attr:`AdditiveGP.locality_radius` from every kept input.
- b is a smooth (quintic) radial factor, 0 within :attr:`AdditiveGP.identity_radius`
  of x* (default ``min_attractor_distance / 2``) and 1 beyond
  ``min_attractor_distance``: g == f exactly in that ball. Pairs closer than
  ``min_attractor_distance`` to x* are dropped.
- Data selection (its own, on the residual error): pairs are inspected in order
  and a pair is kept when ``|h(x) - r| > residual_tol`` [u/s] under the model built
  from the pairs kept so far (the first pair of an empty model is always kept).
  Each kept pair is a rank-one Cholesky append, O(N^2).

Stability, stated honestly: g == f near x* and far from the data, so x* stays
locally asymptotically stable and, for an f with a radially decreasing Lyapunov
function (such as :class:`lmds.LinearDS`), trajectories stay bounded (h is bounded
and zero outside a compact set). Nothing prevents ``f(x) + h(x) = 0`` inside the
data region: there is NO guarantee against spurious attractors or limit cycles
(contrast :class:`lmds.GPMDS`, whose modulation keeps full rank).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from lmds._gp import IncrementalGP
from lmds._model import OnOriginalWithGP
from lmds._validation import as_point, as_points, positive_scalar
from lmds.dynamics import DynamicalSystem
from lmds.exceptions import InvalidInputError
from lmds.settings import GPMDSSettings

#: Pairs whose |xdot| is at most this [u/s] are skipped.
MIN_SPEED = 1e-9


class AdditiveParameters(NamedTuple):
    """The additive term at one point.

    Attributes:
        residual: b(x) h(x), shape (d,) [u/s], the term added to f(x).
        blend: b(x) in [0, 1], the attractor factor.
    """

    residual: np.ndarray
    blend: float


class AdditiveGP(OnOriginalWithGP):
    """``xdot = f(x) + b(x) h(x)`` with h a compactly supported GP on velocity residuals.

    Args:
        original: the original dynamics f.
        settings: the GP's settings, a :class:`lmds.GPMDSSettings` of which this learner
            uses the kernel's part: ``lengthscale`` l [u] (support ~4.47 l in 2-D/3-D),
            ``signal_var`` (here the prior variance of each residual component
            [(u/s)^2]), ``noise_var`` (observation noise variance [(u/s)^2]),
            ``min_attractor_distance`` r0 [u] (pairs nearer x* are dropped; b = 1 beyond
            r0) and ``identity_radius`` (g == f exactly within this distance of x* [u];
            default r0 / 2). Default: its defaults.
        residual_tol: selection threshold on |h(x) - (xdot - f(x))| [u/s].
        **overrides: fields of ``settings`` to change, among those five.
    """

    settings_type = GPMDSSettings
    #: The fields of :class:`lmds.GPMDSSettings` this learner uses.
    SETTINGS_USED = (
        "lengthscale",
        "signal_var",
        "noise_var",
        "min_attractor_distance",
        "identity_radius",
    )

    def __init__(
        self,
        original: DynamicalSystem,
        settings: GPMDSSettings | None = None,
        *,
        residual_tol: float = 0.05,
        **overrides: Any,
    ) -> None:
        unused = sorted(set(overrides) - set(self.SETTINGS_USED))
        if unused:
            raise InvalidInputError(
                f"additive-gp does not use the GP-MDS setting(s) {', '.join(unused)}; "
                f"it uses {', '.join(self.SETTINGS_USED)} and residual_tol"
            )
        if settings is not None and not isinstance(settings, GPMDSSettings):
            raise InvalidInputError(
                f"settings must be an lmds.GPMDSSettings, got {type(settings).__name__}"
            )
        s = (settings or GPMDSSettings()).replace(**overrides)
        lengthscale, signal_var, noise_var = s.lengthscale, s.signal_var, s.noise_var
        self._set_original(original)
        r0 = s.min_attractor_distance
        r_id = r0 / 2 if s.identity_radius is None else s.identity_radius
        self._r0, self._r_id = r0, r_id
        self._tol = positive_scalar(residual_tol, "residual_tol", allow_zero=True)
        self._gp = IncrementalGP(self._dim, self._dim, lengthscale, signal_var, noise_var)
        self._settings = {
            "lengthscale": float(lengthscale),
            "signal_var": float(signal_var),
            "noise_var": float(noise_var),
            "residual_tol": self._tol,
            "min_attractor_distance": r0,
            "identity_radius": r_id,
        }

    # ------------------------------------------------------------------ properties
    @property
    def X(self) -> np.ndarray:
        """Kept inputs, shape (N, d) [u], a copy."""
        return self._gp.X[: self._gp.n].copy()

    @property
    def settings(self) -> dict[str, float]:
        """The resolved settings (constructor keywords)."""
        return dict(self._settings)

    # ------------------------------------------------------------------ training
    def add_demonstration(self, X: np.ndarray, Xdot: np.ndarray) -> int:
        """Add pairs with the in-order selection on the residual error (module docstring).

        Args:
            X: positions, shape (N, d) [u].
            Xdot: velocities, shape (N, d) [u/s].

        Returns:
            The number of pairs kept.
        """
        X, Xdot = self._check_pairs(X, Xdot)
        dist = np.linalg.norm(X - self._f.attractor, axis=1)
        valid = (np.linalg.norm(Xdot, axis=1) > MIN_SPEED) & (dist >= self._r0)
        Xc = X[valid]
        R = Xdot[valid] - self._f.velocity_batch(Xc) if len(Xc) else Xdot[valid]
        tol = self._tol

        def mispredicted(preds: np.ndarray, targets: np.ndarray) -> np.ndarray:
            e = preds - targets
            return np.sqrt(np.einsum("ij,ij->i", e, e)) > tol

        return self._gp.add_selected(Xc, R, mispredicted)

    # ------------------------------------------------------------------ queries
    def _blend(self, dist: float) -> float:
        if dist >= self._r0:
            return 1.0
        if dist <= self._r_id:
            return 0.0
        t = (dist - self._r_id) / (self._r0 - self._r_id)
        return t * t * t * (t * (6.0 * t - 15.0) + 10.0)

    def _blend_batch(self, dist: np.ndarray) -> np.ndarray:
        t = np.clip((dist - self._r_id) / max(self._r0 - self._r_id, 1e-300), 0.0, 1.0)
        b = t * t * t * (t * (6.0 * t - 15.0) + 10.0)
        b[dist >= self._r0] = 1.0
        b[dist <= self._r_id] = 0.0
        return b

    def parameters(self, x: np.ndarray) -> AdditiveParameters:
        """The added term b(x) h(x) and the factor b(x) at one point x, shape (d,) [u]."""
        x = as_point(x, self._dim)
        b = self._blend(float(np.linalg.norm(x - self._f.attractor)))
        h = self._gp.mean(x) * b if b > 0.0 else np.zeros(self._dim)
        return AdditiveParameters(h, b)

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """g(x) = f(x) + b(x) h(x), shape (d,) [u/s], at x of shape (d,) [u]."""
        x = as_point(x, self._dim)
        f = self._f._velocity(x)
        if self._gp.n == 0:
            return f
        e = x - self._f.attractor
        b = self._blend(math.sqrt(float(e @ e)))
        if b == 0.0:
            return f
        return f + b * self._gp.mean(x)

    def velocity_batch(self, X: np.ndarray) -> np.ndarray:
        """g(X), shape (N, d) [u/s], at positions X of shape (N, d) [u]."""
        X = as_points(X, self._dim)
        F = self._f._velocity_batch(X)
        if self._gp.n == 0:
            return F
        b = self._blend_batch(np.linalg.norm(X - self._f.attractor, axis=1))
        return F + b[:, None] * self._gp.mean_batch(X)

    def __repr__(self) -> str:
        return (
            f"AdditiveGP(original={self._f!r}, n_points={self.n_points}, "
            f"locality_radius={self.locality_radius:.4g})"
        )
