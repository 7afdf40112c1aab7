"""Rotations in 2-D, 3-D and N-D, parameterised for regression.

A rotation of R^d is parameterised by ``p = d (d - 1) / 2`` numbers ``theta``:

- d = 2: ``theta = (phi,)``, the angle in radians (counter-clockwise positive);
- d = 3: ``theta`` is the axis-angle vector ``phi * mu`` (rotation by ``phi`` rad
  about the unit axis ``mu``), turned into a matrix by Rodrigues' formula;
- d > 3: ``theta`` holds the upper-triangular coefficients of a skew-symmetric
  generator ``S`` (``S[i, j] = theta[k]`` for ``i < j`` in row-major order), and
  ``R = expm(S)``.

For d = 2 and d = 3 the general rule ``R = expm(S(theta))`` gives exactly the two
closed forms, with ``S(phi) = [[0, -phi], [phi, 0]]`` and ``S(theta) = [theta]_x``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from lmds.exceptions import InvalidInputError

#: Below this angle [rad] a 3-D rotation is taken as the identity (Rodrigues' formula
#: divides by the angle).
SMALL_ANGLE = 1e-12

#: Two directions whose cross-product norm (of unit vectors) is below this are taken
#: as parallel or anti-parallel.
PARALLEL_TOL = 1e-12


def num_params(dim: int) -> int:
    """Number of rotation parameters for R^dim: ``dim (dim - 1) / 2``."""
    if dim < 2:
        raise InvalidInputError(f"rotations need dim >= 2, got {dim}")
    return dim * (dim - 1) // 2


def skew(theta: np.ndarray, dim: int) -> np.ndarray:
    """Skew-symmetric generator S(theta), shape (dim, dim), with ``expm(S) = R(theta)``.

    Args:
        theta: rotation parameters, shape (dim (dim - 1) / 2,).
        dim: the space dimension d >= 2.
    """
    theta = np.asarray(theta, dtype=float)
    p = num_params(dim)
    if theta.shape != (p,):
        raise InvalidInputError(f"theta must have shape ({p},) for dim {dim}, got {theta.shape}")
    S = np.zeros((dim, dim))
    if dim == 2:
        S[0, 1], S[1, 0] = -theta[0], theta[0]
    elif dim == 3:
        x, y, z = theta
        S[:] = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]
    else:
        iu = np.triu_indices(dim, 1)
        S[iu] = theta
        S -= S.T
    return S


def unskew(S: np.ndarray) -> np.ndarray:
    """Inverse of :func:`skew`: the parameters of a skew-symmetric matrix, shape (p,)."""
    S = np.asarray(S, dtype=float)
    if S.ndim != 2 or S.shape[0] != S.shape[1]:
        raise InvalidInputError(f"S must be square, got shape {S.shape}")
    dim = S.shape[0]
    num_params(dim)
    if dim == 2:
        return np.array([S[1, 0]])
    if dim == 3:
        return np.array([S[2, 1], S[0, 2], S[1, 0]])
    return S[np.triu_indices(dim, 1)].copy()


def rotation_matrix(theta: np.ndarray, dim: int) -> np.ndarray:
    """Rotation matrix R(theta), shape (dim, dim).

    Args:
        theta: rotation parameters, shape (dim (dim - 1) / 2,) [rad].
        dim: the space dimension d >= 2.
    """
    theta = np.asarray(theta, dtype=float)
    if dim == 2:
        if theta.shape != (1,):
            raise InvalidInputError(f"theta must have shape (1,) for dim 2, got {theta.shape}")
        c, s = math.cos(theta[0]), math.sin(theta[0])
        return np.array([[c, -s], [s, c]])
    if dim == 3:
        if theta.shape != (3,):
            raise InvalidInputError(f"theta must have shape (3,) for dim 3, got {theta.shape}")
        return _rodrigues(theta)
    return expm(skew(theta, dim))


def _rodrigues(theta: np.ndarray) -> np.ndarray:
    phi = math.sqrt(theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2])
    if phi < SMALL_ANGLE:
        return np.eye(3)
    k = theta / phi
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(phi) * K + (1.0 - math.cos(phi)) * (K @ K)


def rotate_batch(theta: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Apply R(theta_i) to v_i for every row, shape (N, d).

    Args:
        theta: rotation parameters, shape (N, p) with p = d (d - 1) / 2 [rad].
        V: vectors, shape (N, d).
    """
    N, dim = V.shape
    if dim == 2:
        c, s = np.cos(theta[:, 0]), np.sin(theta[:, 0])
        return np.stack([c * V[:, 0] - s * V[:, 1], s * V[:, 0] + c * V[:, 1]], axis=1)
    if dim == 3:
        phi = np.linalg.norm(theta, axis=1)
        small = phi < SMALL_ANGLE
        safe = np.where(small, 1.0, phi)
        k = theta / safe[:, None]
        c, s = np.cos(phi), np.sin(phi)
        kxv = np.cross(k, V)
        kv = np.einsum("ij,ij->i", k, V)
        out = V * c[:, None] + kxv * s[:, None] + k * (kv * (1.0 - c))[:, None]
        out[small] = V[small]
        return out
    out = np.empty_like(V)
    for i in range(N):
        out[i] = expm(skew(theta[i], dim)) @ V[i]
    return out


def perpendicular(u: np.ndarray) -> np.ndarray:
    """A deterministic unit vector perpendicular to the non-zero vector ``u``, shape (d,).

    It is the coordinate axis least aligned with ``u``, made orthogonal to ``u``.
    """
    u = np.asarray(u, dtype=float)
    n = np.linalg.norm(u)
    if n == 0.0:
        raise InvalidInputError("perpendicular() needs a non-zero vector")
    u = u / n
    e = np.zeros_like(u)
    e[int(np.argmin(np.abs(u)))] = 1.0
    w = e - u * (u @ e)
    return w / np.linalg.norm(w)


def minimal_rotation(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Parameters of the minimal rotation taking the direction of ``u`` to that of ``v``.

    The rotation acts in the plane spanned by ``u`` and ``v`` by the angle between
    them, in [0, pi]. Defined results for the degenerate cases:

    - ``u`` or ``v`` zero (no direction): the identity (all-zero parameters);
    - parallel: the identity;
    - anti-parallel: a rotation by pi in the plane of ``u`` and
      :func:`perpendicular` ``(u)``; in 2-D that is ``phi = +pi``.

    Args:
        u: from-vector, shape (d,).
        v: to-vector, shape (d,).

    Returns:
        theta, shape (d (d - 1) / 2,) [rad].
    """
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    if u.ndim != 1 or u.shape != v.shape:
        raise InvalidInputError(f"u and v must be vectors of one shape, got {u.shape}, {v.shape}")
    dim = u.shape[0]
    p = num_params(dim)
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if not (np.isfinite(nu) and np.isfinite(nv)):
        raise InvalidInputError("u and v must be finite")
    if nu == 0.0 or nv == 0.0:
        return np.zeros(p)
    a, b = u / nu, v / nv
    if dim == 2:
        phi = math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])
        if phi == -math.pi:
            phi = math.pi
        return np.array([phi])
    cos = float(np.clip(a @ b, -1.0, 1.0))
    w = b - a * cos  # component of b orthogonal to a
    nw = np.linalg.norm(w)
    if nw < PARALLEL_TOL:
        if cos > 0:
            return np.zeros(p)
        w, phi = perpendicular(a), math.pi
    else:
        w = w / nw
        phi = math.atan2(nw, cos)
    if dim == 3:
        return phi * np.cross(a, w)
    # generator phi * (w a^T - a w^T) rotates a towards w
    return unskew(phi * (np.outer(w, a) - np.outer(a, w)))


def minimal_rotation_matrix(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The matrix of :func:`minimal_rotation`, shape (d, d)."""
    u = np.asarray(u, dtype=float)
    return rotation_matrix(minimal_rotation(u, v), u.shape[0])


def wrap_angle(phi: np.ndarray | float) -> np.ndarray:
    """Wrap angles [rad] to (-pi, pi]."""
    w = np.mod(np.asarray(phi, dtype=float) + math.pi, 2.0 * math.pi) - math.pi
    return np.where(w == -math.pi, math.pi, w)


def unwrap_from_end(phi: np.ndarray) -> np.ndarray:
    """Make a sequence of angles continuous, anchored at its last element.

    The last angle is wrapped to (-pi, pi]; walking backwards, each angle is moved by
    a multiple of 2 pi to lie within pi of its successor. Anchoring at the end (the
    point nearest the attractor) puts every demonstration of one motion on the same
    branch near the attractor.

    Args:
        phi: angles, shape (N,) [rad].

    Returns:
        unwrapped angles, shape (N,) [rad].
    """
    phi = np.asarray(phi, dtype=float)
    if phi.size == 0:
        return phi.copy()
    rev = wrap_angle(phi[::-1])
    steps = wrap_angle(np.diff(rev))
    out = np.concatenate([rev[:1], rev[0] + np.cumsum(steps)])
    return out[::-1].copy()
