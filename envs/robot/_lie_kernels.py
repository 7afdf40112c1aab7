"""Compiled (numba) rotation and SE(3) helpers of the control step's kernels.

MuJoCo's quaternion conversions (``mju_mat2Quat``, ``mju_quat2Mat``, ``mju_normalize4``,
the angular velocity of ``mju_quat2Vel``) and mink's SO(3)/SE(3) Jacobian pieces
(``SO3.ljacinv``, ``_getQ``), written out for :mod:`envs.robot._ik_kernels` and
:mod:`envs.robot._step_kernels`; each is tested against the function it mirrors
(``tests/envs/robot/test_kernels.py``). Compiled code is cached next to this file
(``cache=True``): the first use in a fresh checkout compiles it.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "EPS",
    "jit",
    "mat2quat",
    "mm3",
    "quat2mat",
    "quat_angle",
    "rotation_velocity",
    "se3_getq",
    "skew",
    "so3_ljacinv",
]

EPS = 1e-10  # mink.lie.utils.get_epsilon(float64)
_MINVAL = 1e-15  # MuJoCo's mjMINVAL

jit = numba.njit(cache=True, nogil=True, fastmath=False, boundscheck=False)
"""The kernels' decorator: compiled once, cached on disk, bounds unchecked."""


@jit
def _normalize4(quat: np.ndarray) -> None:
    """``mujoco.mju_normalize4``: scale to unit norm (identity when degenerate)."""
    norm = math.sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3])
    if norm < _MINVAL:
        quat[0] = 1.0
        quat[1] = 0.0
        quat[2] = 0.0
        quat[3] = 0.0
    elif abs(norm - 1.0) > _MINVAL:
        inv = 1.0 / norm
        for i in range(4):
            quat[i] *= inv


@jit
def rotation_velocity(
    quat_to: np.ndarray, quat_from: np.ndarray, dt: float, out: np.ndarray
) -> None:
    """World-frame angular velocity [rad/s] taking ``quat_from`` to ``quat_to`` in ``dt`` [s].

    ``r`` with ``exp(r) R_from = R_to`` (``mju_mulQuat(to, neg(from))``, then
    ``mju_quat2Vel(., 1)``), divided by ``dt``.
    """
    # diff = quat_to * conj(quat_from)
    aw, ax, ay, az = quat_to[0], quat_to[1], quat_to[2], quat_to[3]
    bw, bx, by, bz = quat_from[0], -quat_from[1], -quat_from[2], -quat_from[3]
    dw = aw * bw - ax * bx - ay * by - az * bz
    dx = aw * bx + ax * bw + ay * bz - az * by
    dy = aw * by - ax * bz + ay * bw + az * bx
    dz = aw * bz + ax * by - ay * bx + az * bw
    s = math.sqrt(dx * dx + dy * dy + dz * dz)
    if s < _MINVAL:
        dx, dy, dz = 1.0, 0.0, 0.0
    else:
        inv = 1.0 / s
        dx *= inv
        dy *= inv
        dz *= inv
    speed = 2.0 * math.atan2(s, dw)
    if speed > math.pi:
        speed -= 2.0 * math.pi
    out[0] = dx * speed / dt
    out[1] = dy * speed / dt
    out[2] = dz * speed / dt


@jit
def mat2quat(mat: np.ndarray, quat: np.ndarray) -> None:
    """Unit quaternion (w, x, y, z) of a rotation matrix (9,), as ``mujoco.mju_mat2Quat``."""
    tr = mat[0] + mat[4] + mat[8]
    if tr > 0.0:
        quat[0] = 0.5 * math.sqrt(1.0 + tr)
        quat[1] = 0.25 * (mat[7] - mat[5]) / quat[0]
        quat[2] = 0.25 * (mat[2] - mat[6]) / quat[0]
        quat[3] = 0.25 * (mat[3] - mat[1]) / quat[0]
    elif mat[0] > mat[4] and mat[0] > mat[8]:
        quat[1] = 0.5 * math.sqrt(1.0 + mat[0] - mat[4] - mat[8])
        quat[0] = 0.25 * (mat[7] - mat[5]) / quat[1]
        quat[2] = 0.25 * (mat[1] + mat[3]) / quat[1]
        quat[3] = 0.25 * (mat[2] + mat[6]) / quat[1]
    elif mat[4] > mat[8]:
        quat[2] = 0.5 * math.sqrt(1.0 - mat[0] + mat[4] - mat[8])
        quat[0] = 0.25 * (mat[2] - mat[6]) / quat[2]
        quat[1] = 0.25 * (mat[1] + mat[3]) / quat[2]
        quat[3] = 0.25 * (mat[5] + mat[7]) / quat[2]
    else:
        quat[3] = 0.5 * math.sqrt(1.0 - mat[0] - mat[4] + mat[8])
        quat[0] = 0.25 * (mat[3] - mat[1]) / quat[3]
        quat[1] = 0.25 * (mat[2] + mat[6]) / quat[3]
        quat[2] = 0.25 * (mat[5] + mat[7]) / quat[3]
    _normalize4(quat)


@jit
def quat2mat(quat: np.ndarray, mat: np.ndarray) -> None:
    """Rotation matrix (9,) of a unit quaternion (w, x, y, z), as ``mujoco.mju_quat2Mat``."""
    q0, q1, q2, q3 = quat[0], quat[1], quat[2], quat[3]
    q00, q01, q02, q03 = q0 * q0, q0 * q1, q0 * q2, q0 * q3
    q11, q12, q13 = q1 * q1, q1 * q2, q1 * q3
    q22, q23, q33 = q2 * q2, q2 * q3, q3 * q3
    mat[0] = q00 + q11 - q22 - q33
    mat[4] = q00 - q11 + q22 - q33
    mat[8] = q00 - q11 - q22 + q33
    mat[1] = 2.0 * (q12 - q03)
    mat[2] = 2.0 * (q13 + q02)
    mat[3] = 2.0 * (q12 + q03)
    mat[5] = 2.0 * (q23 - q01)
    mat[6] = 2.0 * (q13 - q02)
    mat[7] = 2.0 * (q23 + q01)


@jit
def quat_angle(xmat: np.ndarray, quat_ref: np.ndarray, scratch: np.ndarray) -> float:
    """Angle [rad] between the rotation ``xmat`` (9,) and the unit quaternion ``quat_ref``."""
    mat2quat(xmat, scratch)
    dot = abs(
        scratch[0] * quat_ref[0]
        + scratch[1] * quat_ref[1]
        + scratch[2] * quat_ref[2]
        + scratch[3] * quat_ref[3]
    )
    return 2.0 * math.acos(dot) if dot < 1.0 else 0.0


@jit
def skew(x: np.ndarray, out: np.ndarray) -> None:
    out[0, 0] = 0.0
    out[0, 1] = -x[2]
    out[0, 2] = x[1]
    out[1, 0] = x[2]
    out[1, 1] = 0.0
    out[1, 2] = -x[0]
    out[2, 0] = -x[1]
    out[2, 1] = x[0]
    out[2, 2] = 0.0


@jit
def so3_ljacinv(w: np.ndarray, out: np.ndarray) -> None:
    """mink's ``SO3.ljacinv``: I - 0.5 [w] + beta [w]^2."""
    theta = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    t2 = theta * theta
    if theta < EPS:
        beta = (1.0 / 12.0) * (1.0 + t2 / 60.0 * (1.0 + t2 / 42.0 * (1.0 + t2 / 40.0)))
    else:
        beta = (1.0 / t2) * (1.0 - (theta * math.sin(theta) / (2.0 * (1.0 - math.cos(theta)))))
    inner = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    for i in range(3):
        for j in range(3):
            out[i, j] = w[i] * w[j]
        out[i, i] -= inner
    for i in range(3):
        for j in range(3):
            out[i, j] *= beta
    a0, a1, a2 = -0.5 * w[0], -0.5 * w[1], -0.5 * w[2]
    out[0, 1] += -a2
    out[0, 2] += a1
    out[1, 0] += a2
    out[1, 2] += -a0
    out[2, 0] += -a1
    out[2, 1] += a0
    out[0, 0] += 1.0
    out[1, 1] += 1.0
    out[2, 2] += 1.0


@jit
def se3_getq(c: np.ndarray, out: np.ndarray) -> None:
    """mink's ``_getQ`` (the translational block of the SE(3) left Jacobian)."""
    w = c[3:]
    theta = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    t2 = theta * theta
    A = 0.5
    if t2 < EPS:
        B = (1.0 / 6.0) + (1.0 / 120.0) * t2
        C = -(1.0 / 24.0) + (1.0 / 720.0) * t2
        D = -(1.0 / 60.0)
    else:
        t4 = t2 * t2
        s = math.sin(theta)
        co = math.cos(theta)
        B = (theta - s) / (t2 * theta)
        C = (1.0 - 0.5 * t2 - co) / t4
        D = (2.0 * theta - 3.0 * s + theta * co) / (2.0 * t4 * theta)
    V = np.empty((3, 3))
    W = np.empty((3, 3))
    skew(c[:3], V)
    skew(w, W)
    VW = mm3(V, W)
    WV = VW.T.copy()
    WVW = mm3(WV, W)
    VWW = mm3(VW, W)
    WVWW = mm3(WVW, W)
    WWVW = mm3(W, WVW)
    for i in range(3):
        for j in range(3):
            out[i, j] = (
                A * V[i, j]
                + B * (WV[i, j] + VW[i, j] + WVW[i, j])
                - C * (VWW[i, j] - VWW[j, i] - 3.0 * WVW[i, j])
                + D * (WVWW[i, j] + WWVW[i, j])
            )


@jit
def mm3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 3 x 3 matrix product a b (plain loops: no BLAS to compile)."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
    return out
