"""Original dynamics f(x): the stable systems that LMDS reshapes.

Every system has ``dim``, ``attractor`` (shape (dim,)), ``velocity(x)`` for one
point of shape (dim,) and ``velocity_batch(X)`` for points of shape (N, dim).
Units are the caller's: positions in [u], velocities in [u/s].
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from lmds._validation import as_point, as_points, positive_scalar
from lmds.exceptions import InvalidInputError, ModelFormatError


class DynamicalSystem(ABC):
    """A first-order autonomous dynamical system xdot = f(x) on R^dim."""

    @property
    @abstractmethod
    def dim(self) -> int:
        """State dimension d."""

    @property
    @abstractmethod
    def attractor(self) -> np.ndarray:
        """The equilibrium x*, shape (d,), read-only."""

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """Velocity f(x), shape (d,), for one position x of shape (d,)."""
        return self._velocity(as_point(x, self.dim))

    def velocity_batch(self, X: np.ndarray) -> np.ndarray:
        """Velocities f(X), shape (N, d), for positions X of shape (N, d)."""
        return self._velocity_batch(as_points(X, self.dim))

    @abstractmethod
    def _velocity(self, x: np.ndarray) -> np.ndarray:
        """f at a checked point (finite, shape (d,))."""

    @abstractmethod
    def _velocity_batch(self, X: np.ndarray) -> np.ndarray:
        """f at checked points (finite, shape (N, d))."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """A JSON-able description from which :func:`ds_from_dict` rebuilds the system."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _cap(v: np.ndarray, max_speed: float | None) -> np.ndarray:
    if max_speed is None:
        return v
    n = math.sqrt(float(v @ v))
    return v * (max_speed / n) if n > max_speed else v


def _cap_batch(V: np.ndarray, max_speed: float | None) -> np.ndarray:
    if max_speed is None:
        return V
    n = np.linalg.norm(V, axis=1)
    scale = np.minimum(1.0, max_speed / np.maximum(n, 1e-300))
    return V * scale[:, None]


#: A vector whose computed norm is within this of 1 counts as unit and is kept as given.
_UNIT_TOL = 8.0 * float(np.finfo(float).eps)


def _unit(n: np.ndarray) -> np.ndarray:
    """``n / |n|``, idempotent: a vector already of unit norm (to rounding) is returned as is.

    Dividing by the computed norm again would move a unit vector by an ulp (the
    norm of ``(0, 0.7071067811865475, 0.7071067811865475)`` computes to
    0.9999999999999999), so a saved and reloaded system would not be the same.
    The normalised result has a computed norm within a few ulp of 1, so a second
    call returns it unchanged.
    """
    with np.errstate(over="ignore", under="ignore"):
        nn = float(np.sqrt(n @ n))
    if abs(nn - 1.0) <= _UNIT_TOL:
        return n.copy()
    n = n / np.max(np.abs(n))  # no overflow or underflow in the norm
    return n / float(np.sqrt(n @ n))


class LinearDS(DynamicalSystem):
    """Linear dynamics ``f(x) = -A (x - x*)``, optionally speed-capped.

    Globally asymptotically stable at x* for any positive-definite A (Lyapunov
    function ``|x - x*|^2`` decreases when the symmetric part of A is positive
    definite, which is what is required here). The speed cap
    ``v * min(1, max_speed / |v|)`` keeps the direction and the equilibrium.

    Args:
        attractor: x*, shape (d,) [u].
        gain: a positive scalar or a (d, d) matrix whose symmetric part is positive
            definite [1/s].
        max_speed: optional speed cap [u/s], > 0.
    """

    def __init__(
        self,
        attractor: np.ndarray,
        gain: float | np.ndarray = 1.0,
        max_speed: float | None = None,
    ) -> None:
        att = np.asarray(attractor, dtype=float)
        if att.ndim != 1 or att.shape[0] < 1 or not np.isfinite(att).all():
            raise InvalidInputError(
                f"attractor must be a finite vector of shape (d,), got {np.shape(attractor)}"
            )
        d = att.shape[0]
        g = np.asarray(gain, dtype=float)
        if g.ndim == 0:
            self._scalar_gain: float | None = positive_scalar(g, "gain")
            A = self._scalar_gain * np.eye(d)
        elif g.shape == (d, d):
            if not np.isfinite(g).all():
                raise InvalidInputError("gain matrix must be finite")
            sym = 0.5 * (g + g.T)
            if np.linalg.eigvalsh(sym).min() <= 0:
                raise InvalidInputError(
                    "gain matrix must be positive definite (its symmetric part has an "
                    "eigenvalue <= 0)"
                )
            self._scalar_gain = None
            A = g.copy()
        else:
            raise InvalidInputError(f"gain must be a scalar or shape ({d}, {d}), got {g.shape}")
        self._dim = d
        self._attractor = _readonly(att)
        self._A = _readonly(A)
        self.max_speed = None if max_speed is None else positive_scalar(max_speed, "max_speed")

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def attractor(self) -> np.ndarray:
        return self._attractor

    @property
    def gain(self) -> np.ndarray:
        """The gain matrix A, shape (d, d), read-only."""
        return self._A

    def _velocity(self, x: np.ndarray) -> np.ndarray:
        e = x - self._attractor
        v = -self._scalar_gain * e if self._scalar_gain is not None else -(self._A @ e)
        return _cap(v, self.max_speed)

    def _velocity_batch(self, X: np.ndarray) -> np.ndarray:
        E = X - self._attractor
        V = -self._scalar_gain * E if self._scalar_gain is not None else -(E @ self._A.T)
        return _cap_batch(V, self.max_speed)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "LinearDS",
            "attractor": self._attractor.tolist(),
            "gain": self._scalar_gain if self._scalar_gain is not None else self._A.tolist(),
            "max_speed": self.max_speed,
        }

    def __repr__(self) -> str:
        gain = self._scalar_gain if self._scalar_gain is not None else "matrix"
        att = self._attractor.tolist()
        return f"LinearDS(attractor={att}, gain={gain}, max_speed={self.max_speed})"


class LimitCycleDS(DynamicalSystem):
    """A planar limit cycle: a circle of given radius, travelled at a given angular speed.

    In the plane (polar coordinates about ``center``) the system is
    ``rdot = -radial_gain (r - radius)``, ``phidot = angular_speed``; every start
    off the centre converges to the circle. In 3-D the plane is the one through
    ``center`` with unit ``normal``, and the offset along the normal decays with
    ``normal_gain``: ``hdot = -normal_gain h``. The centre is an (unstable)
    equilibrium and is reported as ``attractor`` for the common interface.

    Args:
        center: centre of the circle, shape (2,) or (3,) [u].
        radius: circle radius [u], > 0.
        angular_speed: [rad/s], non-zero; positive is counter-clockwise about the
            normal (about +z in 2-D).
        radial_gain: [1/s], > 0.
        normal: normal of the plane, shape (3,), only in 3-D (default +z); it is
            scaled to unit length unless its norm is already 1 to within 8 eps, so
            ``ds_from_dict(ds.to_dict())`` rebuilds the same system bit for bit.
        normal_gain: [1/s], > 0, only in 3-D.
    """

    def __init__(
        self,
        center: np.ndarray,
        radius: float,
        angular_speed: float,
        *,
        radial_gain: float = 2.0,
        normal: np.ndarray | None = None,
        normal_gain: float = 2.0,
    ) -> None:
        c = np.asarray(center, dtype=float)
        if c.shape not in ((2,), (3,)) or not np.isfinite(c).all():
            raise InvalidInputError(f"center must be finite of shape (2,) or (3,), got {c.shape}")
        self._dim = c.shape[0]
        self._center = _readonly(c)
        self.radius = positive_scalar(radius, "radius")
        w = float(angular_speed)
        if not np.isfinite(w) or w == 0.0:
            raise InvalidInputError(f"angular_speed must be finite and non-zero, got {w}")
        self.angular_speed = w
        self.radial_gain = positive_scalar(radial_gain, "radial_gain")
        self.normal_gain = positive_scalar(normal_gain, "normal_gain")
        if self._dim == 2:
            if normal is not None:
                raise InvalidInputError("normal is only used in 3-D")
            basis = np.eye(2)
            n = None
        else:
            n = np.array([0.0, 0.0, 1.0]) if normal is None else np.asarray(normal, dtype=float)
            if n.shape != (3,) or not np.isfinite(n).all() or not np.any(n):
                raise InvalidInputError(
                    f"normal must be a finite non-zero vector of shape (3,), got {normal!r}"
                )
            n = _unit(n)
            e1 = np.cross(n, [1.0, 0.0, 0.0])
            if np.linalg.norm(e1) < 1e-6:
                e1 = np.cross(n, [0.0, 1.0, 0.0])
            e1 /= np.linalg.norm(e1)
            basis = np.stack([e1, np.cross(n, e1)], axis=0)  # rows span the plane
        self._basis = _readonly(basis)
        self._normal = None if n is None else _readonly(n)

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def attractor(self) -> np.ndarray:
        return self._center

    @property
    def normal(self) -> np.ndarray | None:
        """Unit normal of the cycle's plane, shape (3,), or None in 2-D."""
        return self._normal

    def _velocity(self, x: np.ndarray) -> np.ndarray:
        return self._velocity_batch(x[None, :])[0]

    def _velocity_batch(self, X: np.ndarray) -> np.ndarray:
        E = X - self._center
        P = E @ self._basis.T  # (N, 2) in-plane coordinates
        r = np.linalg.norm(P, axis=1)
        safe = np.where(r > 0, r, 1.0)
        radial = P / safe[:, None]
        tangent = np.stack([-radial[:, 1], radial[:, 0]], axis=1)
        v_plane = (-self.radial_gain * (r - self.radius))[:, None] * radial + (
            self.angular_speed * r
        )[:, None] * tangent
        v_plane[r == 0] = 0.0
        V = v_plane @ self._basis
        if self._normal is not None:
            h = E @ self._normal
            V = V - self.normal_gain * h[:, None] * self._normal
        return V

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "LimitCycleDS",
            "center": self._center.tolist(),
            "radius": self.radius,
            "angular_speed": self.angular_speed,
            "radial_gain": self.radial_gain,
            "normal": None if self._normal is None else self._normal.tolist(),
            "normal_gain": self.normal_gain,
        }


def ds_from_dict(spec: dict[str, Any]) -> DynamicalSystem:
    """Rebuild a system from :meth:`DynamicalSystem.to_dict` output."""
    kind = spec.get("type")
    if kind == "LinearDS":
        return LinearDS(
            spec["attractor"], gain=np.asarray(spec["gain"]), max_speed=spec["max_speed"]
        )
    if kind == "LimitCycleDS":
        return LimitCycleDS(
            spec["center"],
            spec["radius"],
            spec["angular_speed"],
            radial_gain=spec["radial_gain"],
            normal=spec["normal"],
            normal_gain=spec["normal_gain"],
        )
    if kind == "SEDS":
        from lmds.seds import SEDS

        return SEDS.from_dict(spec)
    if kind == "LPVDS":
        from lmds.lpvds import LPVDS

        return LPVDS.from_dict(spec)
    raise ModelFormatError(
        f"unknown dynamical system type {kind!r}; valid: LinearDS, LimitCycleDS, SEDS, LPVDS"
    )
