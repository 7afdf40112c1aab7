"""GP-MDS: the modulation of a dynamical system learned by Gaussian processes.

The reshaped system is ``xdot = g(x) = M(x) f(x)`` with
``M(x) = (1 + kappa(x)) R(theta(x))`` (see :mod:`lmds.rotations` for theta).
theta and kappa are the posterior means of independent zero-mean GPs that share
their inputs and kernel. What this implementation guarantees by construction:

- **No spurious attractor.** The predicted kappa is passed through a smooth floor
  map: the identity above ``kappa_floor + b`` and
  ``kappa_floor + b exp((k - kappa_floor - b) / b)`` below, with band width
  ``b = min(0.1, -kappa_floor / 2)``. So ``kappa(x) >= kappa_floor > -1`` for
  any data and M(x) has full rank: g(x) = 0 exactly where f(x) = 0. kappa is
  strictly above the floor until the exponential term drops below half an ulp
  of ``kappa_floor``, which happens once the raw prediction is about 35 band
  widths below ``kappa_floor + b`` (35.1 for the default -0.9); from there on
  kappa equals ``kappa_floor`` exactly (still > -1).
- **Exact locality.** The kernel is Wendland's compactly supported, positive
  definite kernel ``k(r) = s (1 - r/c)_+^m (m r/c + 1)`` with
  ``m = floor(d/2) + 3``, exactly zero for ``r >= c``. Its curvature at r = 0
  equals that of a squared-exponential kernel of the given ``lengthscale`` l,
  which fixes the support ``c = l sqrt(m (m + 1))`` (for d = 2, 3:
  ``c = sqrt(20) l``, about 4.47 l). M(x) == I exactly (and g(x) == f(x)) for
  every x at distance >= :attr:`GPMDS.locality_radius` (= c) from all training
  inputs, the distance taken exactly between the floating-point values. This holds
  for any finite coordinates, however far from the origin (raw millimetres or
  world coordinates at 1e6 included; tested at 10, 1e3, 1e6 and 1e12), as long as
  ``lengthscale >= 1e-150``: squared distances are summed from coordinate
  differences (relative error a few ulp of the distance itself, never the
  cancelling form ``|x|^2 + |xi|^2 - 2 x.xi``), and the kernel is set to exactly
  0 where ``1 - r/c <= (d + 8) eps``, which covers that rounding (the kernel is
  below 1e-70 s there). The data are not centred: a shift would add a rounding
  of the size of the coordinates to every distance.
- **Identity at the attractor.** theta and kappa are multiplied by a smooth radial
  factor that is 0 for ``|x - x*| <= identity_radius`` and 1 for
  ``|x - x*| >= min_attractor_distance`` (the same value in the single-point and
  the batch queries), so M == I exactly in a closed ball around x* and x* keeps
  the local stability of f. ``identity_radius`` must be below
  ``min_attractor_distance`` (a blend of zero width would be a jump).
  ``min_attractor_distance = 0`` (with ``identity_radius = 0``) switches the
  protection off: M == I only at x* itself, and the local stability of x* is
  then not guaranteed. Training points closer than ``min_attractor_distance`` to
  x* are dropped.

Adding a point costs O(N^2) (a rank-one Cholesky append of ``K + noise_var I``);
a query costs O(N d) and never changes the model.
"""

from __future__ import annotations

import math
import os
from typing import Any, NamedTuple

import numpy as np

from lmds import _gpmds_io, rotations
from lmds._gp import IncrementalGP
from lmds._gpmds_io import FORMAT_VERSION
from lmds._model import OnOriginalWithGP
from lmds._modulation import MIN_SPEED, ModulationShape, rodrigues_apply
from lmds._validation import as_point, as_points, positive_scalar
from lmds.dynamics import DynamicalSystem
from lmds.exceptions import InvalidInputError
from lmds.settings import GPMDSSettings

__all__ = ["FORMAT_VERSION", "GPMDS", "MIN_SPEED", "ModulationParameters"]


class ModulationParameters(NamedTuple):
    """The modulation at one point, as used in M = (1 + kappa) R(theta).

    Attributes:
        theta: rotation parameters, shape (d (d - 1) / 2,) [rad].
        kappa: speed factor, >= kappa_floor > -1.
    """

    theta: np.ndarray
    kappa: float


class GPMDS(OnOriginalWithGP):
    """A dynamical system reshaped by a GP-learned local modulation.

    Args:
        original: the original dynamics f, a :class:`lmds.dynamics.DynamicalSystem`.
        settings: the kernel, selection and modulation settings
            (:class:`lmds.GPMDSSettings`, whose docstring gives every field's unit and
            range; default: its defaults, the LASA benchmark's, for positions and
            velocities normalised to unit maximum norm).
        **overrides: fields of ``settings`` to change (``lengthscale=0.05``, ...).
            ``min_attractor_distance = 0`` switches the protection of the attractor
            off (see the module notes).

    Raises:
        InvalidInputError: an unknown setting (the message lists the valid ones), a bad
            value, or an original of dimension < 2.
    """

    #: The type of this learner's settings (the registry lists its fields).
    settings_type = GPMDSSettings

    def __init__(
        self,
        original: DynamicalSystem,
        settings: GPMDSSettings | None = None,
        **overrides: Any,
    ) -> None:
        s = _settings(settings, overrides)
        self._set_original(original)
        if self._dim < 2:
            raise InvalidInputError(f"GP-MDS needs dim >= 2, got {self._dim}")
        self._p = rotations.num_params(self._dim)
        self._shape = ModulationShape(
            original, s.min_attractor_distance, s.identity_radius, s.kappa_floor, s.kappa_max
        )
        self._r_id = self._shape.r_id
        self._sel = {"angle_tol": s.angle_tol, "speed_tol": s.speed_tol}
        self._max_speed = s.max_speed
        self._gp = IncrementalGP(self._dim, self._p + 1, s.lengthscale, s.signal_var, s.noise_var)

    # ------------------------------------------------------------------ properties
    @property
    def X(self) -> np.ndarray:
        """Training inputs, shape (N, d), a read-only copy."""
        return _frozen(self._gp.X[: self._gp.n])

    @property
    def targets(self) -> np.ndarray:
        """Training targets, shape (N, p + 1): theta (p columns) then kappa."""
        return _frozen(self._gp.Y[: self._gp.n])

    @property
    def hyperparameters(self) -> GPMDSSettings:
        """The current settings (``identity_radius`` resolved to its value)."""
        gp = self._gp
        return GPMDSSettings(
            lengthscale=gp.lengthscale,
            signal_var=gp.sf2,
            noise_var=gp.sn2,
            angle_tol=self._sel["angle_tol"],
            speed_tol=self._sel["speed_tol"],
            min_attractor_distance=self._shape.r0,
            identity_radius=self._shape.r_id,
            kappa_floor=self._shape.floor,
            kappa_max=self._shape.kmax,
            max_speed=self._max_speed,
        )

    def set_hyperparameters(
        self,
        *,
        lengthscale: float | None = None,
        signal_var: float | None = None,
        noise_var: float | None = None,
        angle_tol: float | None = None,
        speed_tol: float | None = None,
    ) -> None:
        """Change settings; kernel changes refactorise the kept data at once.

        Arguments left None keep their value (``speed_tol`` cannot be switched off
        here; build a new model for that).
        """
        gp = self._gp
        old = (gp.lengthscale, gp.sf2, gp.sn2)
        gp.set_kernel(
            old[0] if lengthscale is None else lengthscale,
            old[1] if signal_var is None else signal_var,
            old[2] if noise_var is None else noise_var,
        )
        if angle_tol is not None:
            self._sel["angle_tol"] = positive_scalar(angle_tol, "angle_tol", allow_zero=True)
        if speed_tol is not None:
            self._sel["speed_tol"] = positive_scalar(speed_tol, "speed_tol", allow_zero=True)
        if (gp.lengthscale, gp.sf2, gp.sn2) != old and gp.n:
            gp.refactorise()

    # ------------------------------------------------------------------ training
    def add_demonstration(self, X: np.ndarray, Xdot: np.ndarray, *, unwrap: str = "end") -> int:
        """Add a demonstration with the sparse, in-order data selection of LMDS.

        Pairs are inspected in order. Pairs with no direction (|f(x)| or
        |xdot| <= ``MIN_SPEED``) or within ``min_attractor_distance`` of x* are
        skipped. A pair is kept when the model built from the points kept so far
        mispredicts it: rotation error (norm of the parameter difference) above
        ``angle_tol``, or kappa error above ``speed_tol``. The prediction is the
        one the model itself gives, :meth:`parameters`: kappa after the floor map
        (candidates lie at least ``min_attractor_distance`` from x*, where the
        radial factor is 1). Deciding on the unfloored GP mean would keep pairs the
        model already reproduces (a raw -0.96 is served as -0.88 with the default
        floor) and would make the kept set depend on a value no query returns. The first pair of an
        empty model is always kept. In 2-D the angles along the demonstration
        are unwrapped backwards from its last valid pair (nearest the attractor),
        see :func:`lmds.rotations.unwrap_from_end`.

        Args:
            X: positions, shape (N, d) [u].
            Xdot: demonstrated velocities, shape (N, d) [u/s].
            unwrap: 2-D angle unwrapping: "end" (anchored at the end, the default and
                the right choice), "start" (forward from the first pair, which puts
                demonstrations of one motion on different 2 pi branches; kept for
                comparison) or "none" (each angle in (-pi, pi]).

        Returns:
            The number of pairs kept.
        """
        if unwrap not in ("end", "start", "none"):
            raise InvalidInputError(f"unwrap must be 'end', 'start' or 'none', got {unwrap!r}")
        X, Xdot = self._check_pairs(X, Xdot)
        idx, Y = self._shape.targets(X, Xdot, unwrap=unwrap)
        atol = self._sel["angle_tol"]
        stol = self._sel["speed_tol"]
        p = self._p

        def mispredicted(preds: np.ndarray, targets: np.ndarray) -> np.ndarray:
            dth = preds[:, :p] - targets[:, :p]
            err = np.abs(dth[:, 0]) if p == 1 else np.sqrt(np.einsum("ij,ij->i", dth, dth))
            bad = err > atol
            if stol is not None:
                bad |= np.abs(self._shape.floor_array(preds[:, p]) - targets[:, p]) > stol
            return bad

        return self._gp.add_selected(X[idx], Y, mispredicted)

    def add_points(self, X: np.ndarray, Xdot: np.ndarray) -> int:
        """Add every valid pair without selection (no 2-D unwrapping; angles in (-pi, pi]).

        Pairs with no direction or within ``min_attractor_distance`` of x* are
        skipped, as in :meth:`add_demonstration`.

        Args:
            X: positions, shape (N, d) [u].
            Xdot: velocities, shape (N, d) [u/s].

        Returns:
            The number of pairs added.
        """
        X, Xdot = self._check_pairs(X, Xdot)
        idx, Y = self._shape.targets(X, Xdot, unwrap="none")
        self._gp.add_all(X[idx], Y)
        return len(idx)

    def clear(self) -> None:
        """Forget all training data (M == I everywhere)."""
        self._gp.clear()

    # ------------------------------------------------------------------ queries
    def _params(self, x: np.ndarray) -> tuple[np.ndarray, float] | None:
        """(theta, kappa) at x, or None where M == I exactly (no data, or b(x) == 0).

        Where every kernel value is 0 the GP means are exactly 0, and so M == I exactly.
        """
        gp = self._gp
        if gp.n == 0:
            return None
        shape = self._shape
        b = shape.blend(x)
        if b == 0.0:
            return None
        raw = gp.mean(x)
        kappa = b * shape.floor_map(float(raw[self._p]))
        return raw[: self._p] * b, kappa

    def parameters(self, x: np.ndarray) -> ModulationParameters:
        """theta(x) and kappa(x) of the modulation at one point x, shape (d,) [u]."""
        x = as_point(x, self._dim)
        params = self._params(x)
        if params is None:
            return ModulationParameters(np.zeros(self._p), 0.0)
        return ModulationParameters(params[0].copy(), params[1])

    def modulation(self, x: np.ndarray) -> np.ndarray:
        """The modulation matrix M(x) = (1 + kappa) R(theta), shape (d, d)."""
        x = as_point(x, self._dim)
        params = self._params(x)
        if params is None:
            return np.eye(self._dim)
        theta, kappa = params
        return (1.0 + kappa) * rotations.rotation_matrix(theta, self._dim)

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """g(x) = M(x) f(x), shape (d,), at one position x of shape (d,) [u]."""
        x = as_point(x, self._dim)
        f = self._f._velocity(x)
        gp, p = self._gp, self._p
        # the operations of _params, with theta and kappa on Python floats (the same
        # IEEE products as on the arrays)
        if gp.n == 0 or (b := self._shape.blend(x)) == 0.0:
            return self._cap(f)
        raw = gp.mean(x).tolist()
        s = 1.0 + b * self._shape.floor_map(raw[p])
        if p == 1:
            t = raw[0] * b
            c, sn = math.cos(t), math.sin(t)
            f0, f1 = f.tolist()
            f = np.array([s * (c * f0 - sn * f1), s * (sn * f0 + c * f1)])
        elif p == 3:
            f = rodrigues_apply((raw[0] * b, raw[1] * b, raw[2] * b), f, s)
        else:
            theta = np.array(raw[:p]) * b
            f = s * (rotations.rotation_matrix(theta, self._dim) @ f)
        return self._cap(f)

    def _cap(self, v: np.ndarray) -> np.ndarray:
        if self._max_speed is None:
            return v
        n = math.sqrt(float(v @ v))
        return v * (self._max_speed / n) if n > self._max_speed else v

    def parameters_batch(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """theta and kappa at many points.

        Args:
            X: positions, shape (N, d) [u].

        Returns:
            theta, shape (N, p) [rad], and kappa, shape (N,).
        """
        X = as_points(X, self._dim)
        return self._params_batch(X)

    def _params_batch(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._gp.mean_batch(X)
        out[:, self._p] = self._shape.floor_array(out[:, self._p])
        out *= self._shape.blend_batch(X)[:, None]
        return out[:, : self._p], out[:, self._p].copy()

    def velocity_batch(self, X: np.ndarray) -> np.ndarray:
        """g(X), shape (N, d), at positions X of shape (N, d) [u]."""
        X = as_points(X, self._dim)
        F = self._f._velocity_batch(X)
        theta, kappa = self._params_batch(X)
        V = rotations.rotate_batch(theta, F) * (1.0 + kappa)[:, None]
        if self._max_speed is not None:
            nv = np.linalg.norm(V, axis=1)
            V *= np.minimum(1.0, self._max_speed / np.maximum(nv, 1e-300))[:, None]
        return V

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the model to ``path`` (.npz, format version 1), atomically.

        The file holds the original dynamics, the settings and the exact state
        (training data, Cholesky factor, weights), so :meth:`load` reproduces the
        model bit for bit.
        """
        _gpmds_io.save(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> GPMDS:
        """Read a model written by :meth:`save`.

        The file is parsed without pickle: a zip archive whose entries are .npy
        arrays of float64 (and one string, the JSON meta entry). Every check that
        fails raises :class:`lmds.exceptions.ModelFormatError` naming the file and
        the problem: unreadable or not a zip archive (empty, truncated, random
        bytes), a corrupted entry (bad CRC), a missing entry, a bad .npy header,
        a wrong dtype or shape, non-finite values, meta that is not JSON or not a
        GP-MDS model, an unknown format version, invalid settings or original
        dynamics, and a Cholesky factor or weights that do not belong to the data.

        Args:
            path: the .npz file.

        Returns:
            The model, bit for bit as saved.
        """
        return _gpmds_io.load(cls, path, GPMDSSettings.names())

    def __repr__(self) -> str:
        return (
            f"GPMDS(original={self._f!r}, n_points={self._gp.n}, "
            f"lengthscale={self._gp.lengthscale}, locality_radius={self._gp.c:.4g})"
        )


def _frozen(a: np.ndarray) -> np.ndarray:
    out = a.copy()
    out.setflags(write=False)
    return out


def _settings(settings: GPMDSSettings | None, overrides: dict[str, Any]) -> GPMDSSettings:
    """``settings`` (default: :class:`GPMDSSettings`'s) with ``overrides`` applied."""
    if settings is None:
        settings = GPMDSSettings()
    elif not isinstance(settings, GPMDSSettings):
        raise InvalidInputError(
            f"settings must be an lmds.GPMDSSettings, got {type(settings).__name__}"
        )
    return settings.replace(**overrides) if overrides else settings
