"""Compiled (numba) kernels of the control step: the IK's QP and the per-step bookkeeping.

The Cartesian-velocity controller spends its time in Python bookkeeping on 3- and
7-vectors, not in physics or in the solver (``benchmarks/bench_loop.py``). These kernels
do that arithmetic in one compiled call each, on preallocated arrays:

- :func:`frame_qp`: mink's ``FrameTask`` residual and Jacobian (the SE(3) right-minus
  error and ``-jlog(T_tb) J_body``, mink's formulas and epsilon branches), weighted by
  the task's costs and gain, plus the ``PostureTask`` and the damping: the QP objective
  ``(H, c)`` of ``mink.solve_ik`` on the arm's dofs, and its box bounds (mink's
  ``ConfigurationLimit`` and ``VelocityLimit``);
- :func:`solve_unconstrained`: the QP's minimiser when no inequality is active,
  ``H x = -c`` by Cholesky, and whether it lies inside the box; only when it does not
  (or an obstacle row binds) is the QP handed to DAQP;
- :func:`advance_position`, :func:`after_ik`, :func:`measure`: the reference pose, the
  joint reference and the status figures of a step.

Every kernel has a test against the mink or MuJoCo function it replaces
(``tests/envs/robot/test_kernels.py``). Compiled code is cached next to this file
(``cache=True``); the first use in a fresh checkout compiles it (a few seconds).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "advance_position",
    "after_ik",
    "frame_qp",
    "mat2quat",
    "measure",
    "near_bounds",
    "position_servo",
    "quat2mat",
    "quat_angle",
    "rotation_velocity",
    "solve_unconstrained",
    "sphere_box_broadphase",
    "torque_acceleration",
    "torque_command",
    "unmoved",
]

_EPS = 1e-10  # mink.lie.utils.get_epsilon(float64)
_MINVAL = 1e-15  # MuJoCo's mjMINVAL

_jit = numba.njit(cache=True, nogil=True, fastmath=False, boundscheck=False)


@_jit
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


@_jit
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


@_jit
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


@_jit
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


@_jit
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


@_jit
def _skew(x: np.ndarray, out: np.ndarray) -> None:
    out[0, 0] = 0.0
    out[0, 1] = -x[2]
    out[0, 2] = x[1]
    out[1, 0] = x[2]
    out[1, 1] = 0.0
    out[1, 2] = -x[0]
    out[2, 0] = -x[1]
    out[2, 1] = x[0]
    out[2, 2] = 0.0


@_jit
def _so3_ljacinv(w: np.ndarray, out: np.ndarray) -> None:
    """mink's ``SO3.ljacinv``: I - 0.5 [w] + beta [w]^2."""
    theta = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    t2 = theta * theta
    if theta < _EPS:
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


@_jit
def _se3_getq(c: np.ndarray, out: np.ndarray) -> None:
    """mink's ``_getQ`` (the translational block of the SE(3) left Jacobian)."""
    w = c[3:]
    theta = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    t2 = theta * theta
    A = 0.5
    if t2 < _EPS:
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
    _skew(c[:3], V)
    _skew(w, W)
    VW = _mm3(V, W)
    WV = VW.T.copy()
    WVW = _mm3(WV, W)
    VWW = _mm3(VW, W)
    WVWW = _mm3(WVW, W)
    WWVW = _mm3(W, WVW)
    for i in range(3):
        for j in range(3):
            out[i, j] = (
                A * V[i, j]
                + B * (WV[i, j] + VW[i, j] + WVW[i, j])
                - C * (VWW[i, j] - VWW[j, i] - 3.0 * WVW[i, j])
                + D * (WVWW[i, j] + WWVW[i, j])
            )


@_jit
def _mm3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 3 x 3 matrix product a b (plain loops: no BLAS to compile)."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
    return out


@_jit
def frame_qp(
    xpos: np.ndarray,
    xmat: np.ndarray,
    jacp: np.ndarray,
    jacr: np.ndarray,
    target: np.ndarray,
    cost: np.ndarray,
    gain: float,
    lm_damping: float,
    q: np.ndarray,
    posture_target: np.ndarray,
    posture_c_scale: float,
    posture_diag: np.ndarray,
    q_limits: np.ndarray,
    limit_gain: float,
    vmax_dt: np.ndarray,
    vi: np.ndarray,
    H: np.ndarray,
    c: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> float:
    """The IK step's QP on the arm dofs: ``min 1/2 x^T H x + c^T x``, ``lo <= x <= hi``.

    The objective is mink's ``FrameTask`` (weighted residual ``W x + e_w``) plus the
    ``PostureTask`` towards ``posture_target`` and the Levenberg-Marquardt terms; the
    bounds are the ``ConfigurationLimit`` (``gain (limit - q)``) and ``VelocityLimit``
    (``vmax dt``) of one control step, as ``mink.solve_ik`` builds them.

    Args:
        xpos: the frame's position (3,) [m] in the IK configuration.
        xmat: its rotation matrix (9,).
        jacp, jacr: ``mj_jacSite``'s translational and rotational Jacobians (3, nv).
        target: the target pose (7,): quaternion (w, x, y, z), position [m].
        cost: the frame task's cost (6,): position [1/m] x3, orientation [1/rad] x3.
        gain: the frame task's gain.
        lm_damping: the frame task's Levenberg-Marquardt damping.
        q: the arm joints of the IK configuration (n,) [rad].
        posture_target: the posture task's target (n,) [rad].
        posture_c_scale: posture cost^2 * posture gain.
        posture_diag: the posture Hessian's diagonal plus the solver damping (n,).
        q_limits: joint bounds kept by the IK, (2, n) [rad].
        limit_gain: the configuration limit's gain.
        vmax_dt: velocity limit times the control period (n,) [rad].
        vi: the arm's dof indices (n,).
        H: receives the Hessian (n, n).
        c: receives the linear term (n,).
        lo, hi: receive the bounds on the step (n,) [rad].

    Returns:
        The Levenberg-Marquardt term ``mu`` added to the diagonal of ``H``.
    """
    n = q.shape[0]
    # The target and the frame as rotation matrices.
    Rt = np.empty(9)
    quat2mat(target[:4], Rt)
    # T_tb = T_target^-1 T_frame: R_tb = R_t^T R_f, p_tb = R_t^T (p_f - p_t).
    Rtb = np.empty(9)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += Rt[3 * k + i] * xmat[3 * k + j]
            Rtb[3 * i + j] = s
    d0 = xpos[0] - target[4]
    d1 = xpos[1] - target[5]
    d2 = xpos[2] - target[6]
    ptb = np.empty(3)
    for i in range(3):
        ptb[i] = Rt[i] * d0 + Rt[3 + i] * d1 + Rt[6 + i] * d2
    # xi = log(T_tb) (SO3.log on the quaternion, then SE3.log's V^-1).
    qtb = np.empty(4)
    mat2quat(Rtb, qtb)
    if qtb[0] < 0.0:
        for i in range(4):
            qtb[i] = -qtb[i]
    omega = np.zeros(3)
    vn = math.sqrt(qtb[1] ** 2 + qtb[2] ** 2 + qtb[3] ** 2)
    if vn >= _EPS:
        f = 2.0 * math.atan2(vn, qtb[0]) / vn
        omega[0] = f * qtb[1]
        omega[1] = f * qtb[2]
        omega[2] = f * qtb[3]
    theta = math.sqrt(omega[0] ** 2 + omega[1] ** 2 + omega[2] ** 2)
    t2 = theta * theta
    S = np.empty((3, 3))
    _skew(omega, S)
    S2 = _mm3(S, S)
    if t2 < _EPS:
        k2 = 1.0 / 12.0
    else:
        half = 0.5 * theta
        k2 = (1.0 - 0.5 * theta * math.cos(half) / math.sin(half)) / t2
    xi = np.empty(6)
    for i in range(3):
        s = ptb[i]
        for j in range(3):
            s += (-0.5 * S[i, j] + k2 * S2[i, j]) * ptb[j]
        xi[i] = s
        xi[3 + i] = omega[i]
    # The error e = log(T_bt) = -xi; jlog(T_tb) = rjacinv(xi) = SE3.ljacinv(e).
    e = -xi
    Jl = np.zeros((6, 6))
    if e[3] * e[3] + e[4] * e[4] + e[5] * e[5] < _EPS:
        for i in range(6):
            Jl[i, i] = 1.0
    else:
        Ji = np.empty((3, 3))
        _so3_ljacinv(e[3:], Ji)
        Q = np.empty((3, 3))
        _se3_getq(e, Q)
        Jl[:3, :3] = Ji
        Jl[3:, 3:] = Ji
        JQJ = _mm3(_mm3(Ji, Q), Ji)
        for i in range(3):
            for j in range(3):
                Jl[i, 3 + j] = -JQJ[i, j]
    # Body Jacobian of the frame: blockdiag(R_f^T, R_f^T) [jacp; jacr], arm dofs only.
    Jb = np.empty((6, n))
    for a in range(n):
        col = vi[a]
        for i in range(3):
            sp = 0.0
            sr = 0.0
            for k in range(3):
                sp += xmat[3 * k + i] * jacp[k, col]
                sr += xmat[3 * k + i] * jacr[k, col]
            Jb[i, a] = sp
            Jb[3 + i, a] = sr
    # Task Jacobian -Jl Jb, weighted: W = cost * (-Jl Jb); weighted error -gain cost e.
    Wt = np.empty((6, n))
    for i in range(6):
        for a in range(n):
            s = 0.0
            for k in range(6):
                s += Jl[i, k] * Jb[k, a]
            Wt[i, a] = -cost[i] * s
    we = np.empty(6)
    mu = 0.0
    for i in range(6):
        we[i] = cost[i] * (-gain * e[i])
        mu += we[i] * we[i]
    mu *= lm_damping
    for a in range(n):
        for b in range(a, n):
            s = 0.0
            for i in range(6):
                s += Wt[i, a] * Wt[i, b]
            H[a, b] = s
            H[b, a] = s
        s = 0.0
        for i in range(6):
            s += we[i] * Wt[i, a]
        c[a] = -s + posture_c_scale * (q[a] - posture_target[a])
        H[a, a] += posture_diag[a] + mu
        # Box bounds: gain (limit - q), clipped to the velocity limit.
        lower = limit_gain * (q_limits[0, a] - q[a])
        upper = limit_gain * (q_limits[1, a] - q[a])
        if lower < -vmax_dt[a]:
            lower = -vmax_dt[a]
        if upper > vmax_dt[a]:
            upper = vmax_dt[a]
        if lower > upper:  # never an empty box (q_ref stays inside)
            lower = upper
        lo[a] = lower
        hi[a] = upper
    return mu


@_jit
def solve_unconstrained(
    H: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray, L: np.ndarray
) -> int:
    """Minimise ``1/2 x^T H x + c^T x`` without constraints (Cholesky of ``H``).

    Args:
        H: the Hessian (n, n), symmetric positive definite.
        c: the linear term (n,).
        lo, hi: the box (n,), to test the solution against.
        x: receives the minimiser (n,).
        L: scratch (n, n) for the Cholesky factor.

    Returns:
        0: ``x`` lies inside the box (it is the box QP's solution); 1: ``x`` leaves
        the box (the box QP must be solved); -1: ``H`` is not positive definite or the
        result is not finite.
    """
    n = c.shape[0]
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return -1
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    # L y = -c, then L^T x = y.
    for i in range(n):
        s = -c[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    inside = 0
    for i in range(n):
        if not math.isfinite(x[i]):
            return -1
        if x[i] < lo[i] or x[i] > hi[i]:
            inside = 1
    return inside


@_jit
def advance_position(
    v: np.ndarray,
    dt: float,
    p_cmd: np.ndarray,
    p_ref: np.ndarray,
    p_act: np.ndarray,
    max_lead: float,
    quat_ref: np.ndarray,
    quat_act: np.ndarray,
    cos_half_lead: float,
    target: np.ndarray,
) -> int:
    """Integrate a linear velocity command into the reference position, bound its lead.

    ``p_cmd += v dt``, ``p_ref += v dt``; when ``|p_ref - p_act| > max_lead`` the
    reference is pulled back onto that sphere. The IK target (7,) gets the reference
    pose.

    Args:
        v: the command (3,) [m/s].
        dt: the control period [s].
        p_cmd, p_ref: the unclamped integral and the reference position (3,) [m].
        p_act: the actual end-effector position (3,) [m].
        max_lead: the largest lead [m].
        quat_ref, quat_act: the reference and actual orientation (w, x, y, z).
        cos_half_lead: cos(max_lead_angle / 2).
        target: receives (quat_ref, p_ref) (7,).

    Returns:
        Bit 0: the position was clamped; bit 1: the orientation leads by more than
        ``max_lead_angle`` (the caller clamps it).
    """
    flags = 0
    d2 = 0.0
    for i in range(3):
        s = v[i] * dt
        p_cmd[i] += s
        p_ref[i] += s
        d = p_ref[i] - p_act[i]
        d2 += d * d
    dist = math.sqrt(d2)
    if dist > max_lead:
        f = max_lead / dist
        for i in range(3):
            p_ref[i] = p_act[i] + (p_ref[i] - p_act[i]) * f
        flags |= 1
    dot = abs(
        quat_ref[0] * quat_act[0]
        + quat_ref[1] * quat_act[1]
        + quat_ref[2] * quat_act[2]
        + quat_ref[3] * quat_act[3]
    )
    if dot < cos_half_lead:
        flags |= 2
    for i in range(4):
        target[i] = quat_ref[i]
    for i in range(3):
        target[4 + i] = p_ref[i]
    return flags


@_jit
def after_ik(
    dq: np.ndarray,
    q_prev: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    dt: float,
    ik_xpos: np.ndarray,
    ik_xmat: np.ndarray,
    p_ref: np.ndarray,
    quat_ref: np.ndarray,
    p_act: np.ndarray,
    quat_act: np.ndarray,
    p_prev: np.ndarray,
    quat_prev: np.ndarray,
    scratch: np.ndarray,
    out: np.ndarray,
) -> None:
    """The joint reference of the IK step and its residuals; remember the actual pose.

    ``qd = dq / dt``, ``qdd = (qd - qd_old) / dt`` (in place); ``out[0]`` receives the
    IK residual [m] (``|x_ik - p_ref|``) and ``out[1]`` its orientation error [rad];
    ``p_prev``/``quat_prev`` the actual pose before the physics runs.

    Args:
        dq: the IK step on the arm dofs (n,) [rad].
        q_prev: the arm joints before the step (n,) [rad] (unchanged).
        qd, qdd: the reference velocity and acceleration (n,), updated.
        dt: the control period [s].
        ik_xpos, ik_xmat: the site's pose in the IK configuration after the step.
        p_ref, quat_ref: the reference pose.
        p_act, quat_act: the actual pose (copied to ``p_prev``/``quat_prev``).
        scratch: (4,) scratch.
        out: (2,) receives the residuals.
    """
    for i in range(dq.shape[0]):
        v = dq[i] / dt
        qdd[i] = (v - qd[i]) / dt
        qd[i] = v
    d2 = 0.0
    for i in range(3):
        d = ik_xpos[i] - p_ref[i]
        d2 += d * d
        p_prev[i] = p_act[i]
    for i in range(4):
        quat_prev[i] = quat_act[i]
    out[0] = math.sqrt(d2)
    out[1] = quat_angle(ik_xmat, quat_ref, scratch)


@_jit
def measure(
    xpos: np.ndarray,
    xmat: np.ndarray,
    v: np.ndarray,
    dt: float,
    p_act: np.ndarray,
    quat_act: np.ndarray,
    p_prev: np.ndarray,
    quat_prev: np.ndarray,
    p_ref: np.ndarray,
    quat_ref: np.ndarray,
    achieved_v: np.ndarray,
    achieved_w: np.ndarray,
    out: np.ndarray,
) -> None:
    """Read the actual pose after the physics and the step's errors.

    ``p_act``/``quat_act`` get the site's pose, ``achieved_v`` and ``achieved_w`` the
    mean linear [m/s] and angular [rad/s] velocity since ``p_prev``/``quat_prev``;
    ``out`` receives the velocity error |achieved - v| [m/s], the position error
    |p_ref - p_act| [m] and the orientation error [rad].
    """
    for i in range(3):
        p_act[i] = xpos[i]
    mat2quat(xmat, quat_act)
    ev = 0.0
    ep = 0.0
    for i in range(3):
        a = (p_act[i] - p_prev[i]) / dt
        achieved_v[i] = a
        ev += (a - v[i]) ** 2
        ep += (p_ref[i] - p_act[i]) ** 2
    out[0] = math.sqrt(ev)
    out[1] = math.sqrt(ep)
    rotation_velocity(quat_act, quat_prev, dt, achieved_w)
    dot = abs(
        quat_act[0] * quat_ref[0]
        + quat_act[1] * quat_ref[1]
        + quat_act[2] * quat_ref[2]
        + quat_act[3] * quat_ref[3]
    )
    out[2] = 2.0 * math.acos(dot) if dot < 1.0 else 0.0


@_jit
def near_bounds(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether any ``x[i]`` lies within 1e-9 of its bound ``lo[i]`` or ``hi[i]``."""
    for i in range(x.shape[0]):
        if x[i] <= lo[i] + 1e-9 or x[i] >= hi[i] - 1e-9:
            return True
    return False


@_jit
def position_servo(
    q_ref: np.ndarray,
    qd_ref: np.ndarray,
    kv_over_kp: np.ndarray,
    bias: np.ndarray,
    kp: np.ndarray,
    use_feedforward: bool,
    use_bias: bool,
    ctrl_lo: np.ndarray,
    ctrl_hi: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
) -> None:
    """Position actuators' targets ``q_ref + (kv qd_ref + b) / kp``, clipped to the
    control range, written to ``ctrl[act]``.

    Args:
        q_ref, qd_ref: the reference (n,) [rad], [rad/s].
        kv_over_kp, kp: the servo gains (n,).
        bias: the bias forces (n,) [N m] (read only when ``use_bias``).
        use_feedforward, use_bias: the velocity feed-forward and bias terms.
        ctrl_lo, ctrl_hi: the control range (n,).
        ctrl: MuJoCo's ``data.ctrl``.
        act: the actuator ids (n,).
    """
    for i in range(q_ref.shape[0]):
        t = q_ref[i]
        if use_feedforward:
            t += kv_over_kp[i] * qd_ref[i]
        if use_bias:
            t += bias[i] / kp[i]
        if t < ctrl_lo[i]:
            t = ctrl_lo[i]
        if t > ctrl_hi[i]:
            t = ctrl_hi[i]
        ctrl[act[i]] = t


@_jit
def torque_acceleration(
    q_ref: np.ndarray,
    q: np.ndarray,
    qd_ref: np.ndarray,
    qd: np.ndarray,
    kp: float,
    kd: float,
    qdd_ref: np.ndarray,
    use_feedforward: bool,
    out: np.ndarray,
) -> None:
    """The impedance's joint acceleration ``qdd_ref + kp (q_ref - q) + kd (qd_ref - qd)``."""
    for i in range(q.shape[0]):
        a = (q_ref[i] - q[i]) * kp + (qd_ref[i] - qd[i]) * kd
        if use_feedforward:
            a += qdd_ref[i]
        out[i] = a


@_jit
def torque_command(
    tau: np.ndarray,
    damping: np.ndarray,
    qd: np.ndarray,
    gear: np.ndarray,
    ctrl_lo: np.ndarray,
    ctrl_hi: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
) -> None:
    """Motor commands ``(tau + damping qd) / gear``, clipped, written to ``ctrl[act]``."""
    for i in range(tau.shape[0]):
        t = (tau[i] + damping[i] * qd[i]) / gear[i]
        if t < ctrl_lo[i]:
            t = ctrl_lo[i]
        if t > ctrl_hi[i]:
            t = ctrl_hi[i]
        ctrl[act[i]] = t


@_jit
def sphere_box_broadphase(
    geom_xpos: np.ndarray,
    geom_xmat: np.ndarray,
    arm: np.ndarray,
    obstacles: np.ndarray,
    aabb_center: np.ndarray,
    aabb_half: np.ndarray,
    reach_sq: np.ndarray,
    reach: np.ndarray,
    grid: np.ndarray,
    found: np.ndarray,
) -> tuple[int, float]:
    """Obstacle pairs whose arm-geom bounding sphere comes within reach of the obstacle's box.

    For each (obstacle o, arm geom g) with ``grid[o, g] >= 0``: the squared distance from
    the arm geom's centre to the obstacle's bounding box, in the obstacle's frame, against
    ``reach_sq[g]`` (the squared bounding radius plus detection distance).

    Args:
        geom_xpos, geom_xmat: MuJoCo's ``data.geom_xpos`` (ngeom, 3) and ``geom_xmat``
            (ngeom, 9).
        arm: the arm geom ids (na,); obstacles: the obstacle geom ids (no,).
        aabb_center, aabb_half: the obstacles' local boxes (no, 3).
        reach_sq, reach: per arm geom, (rbound + detection distance) squared and plain.
        grid: the pair index of each (obstacle, arm geom), -1 for none, (no, na).
        found: receives the pair indices that survive (row-major order).

    Returns:
        (number of survivors, the smallest margin ``distance - reach`` [m] over all
        pairs; meaningful when none survives).
    """
    count = 0
    slack = np.inf
    for o in range(obstacles.shape[0]):
        go = obstacles[o]
        for g in range(arm.shape[0]):
            idx = grid[o, g]
            if idx < 0:
                continue
            ga = arm[g]
            d0 = geom_xpos[ga, 0] - geom_xpos[go, 0]
            d1 = geom_xpos[ga, 1] - geom_xpos[go, 1]
            d2 = geom_xpos[ga, 2] - geom_xpos[go, 2]
            dist_sq = 0.0
            for j in range(3):
                local = (
                    d0 * geom_xmat[go, j] + d1 * geom_xmat[go, 3 + j] + d2 * geom_xmat[go, 6 + j]
                )
                local = abs(local - aabb_center[o, j]) - aabb_half[o, j]
                if local > 0.0:
                    dist_sq += local * local
            if dist_sq <= reach_sq[g]:
                found[count] = idx
                count += 1
            else:
                margin = math.sqrt(dist_sq) - reach[g]
                if margin < slack:
                    slack = margin
    return count, slack


@_jit
def unmoved(
    geom_xpos: np.ndarray,
    geom_xmat: np.ndarray,
    watched: np.ndarray,
    seen_xpos: np.ndarray,
    obstacles: np.ndarray,
    seen_xmat: np.ndarray,
    slack: float,
) -> bool:
    """Whether no watched geom moved by half ``slack`` (and no obstacle rotated) since seen.

    The test is ``2 sqrt(sum of squared displacements) < slack - 1e-9``: the sum bounds
    the largest displacement.
    """
    moved = 0.0
    for k in range(watched.shape[0]):
        g = watched[k]
        for j in range(3):
            d = geom_xpos[g, j] - seen_xpos[k, j]
            moved += d * d
    if not 2.0 * math.sqrt(moved) < slack - 1e-9:
        return False
    for k in range(obstacles.shape[0]):
        g = obstacles[k]
        for j in range(9):
            if geom_xmat[g, j] != seen_xmat[k, j]:
                return False
    return True


# ---------------------------------------------------------------------------
# Packed kernels of the control step: few array arguments (each costs a dispatch).

POSE_SIZE = 25
"""Layout of :class:`envs.robot.reference.PoseReference`'s buffer: ``p_cmd`` [0:3],
``p_ref`` [3:6], ``p_act`` [6:9], ``quat_ref`` [9:13], ``quat_act`` [13:17], ``p_prev``
[17:20], ``quat_prev`` [21:25]."""


@_jit
def pose_step(
    v: np.ndarray, dt: float, pose: np.ndarray, max_lead: float, cos_half: float, target: np.ndarray
) -> int:
    """:func:`advance_position` on the packed pose buffer (see :data:`POSE_SIZE`)."""
    return advance_position(
        v, dt, pose[0:3], pose[3:6], pose[6:9], max_lead, pose[9:13], pose[13:17], cos_half, target
    )


@_jit
def ik_step(
    xpos: np.ndarray,
    xmat: np.ndarray,
    jac: np.ndarray,
    target: np.ndarray,
    q: np.ndarray,
    vi: np.ndarray,
    fpar: np.ndarray,
    arm: np.ndarray,
    qp: np.ndarray,
) -> int:
    """:func:`frame_qp` then :func:`solve_unconstrained` on packed arguments.

    Args:
        xpos, xmat: the frame's pose in the IK configuration.
        jac: ``mj_jacSite``'s Jacobians stacked (6, nv): translation, rotation.
        target: the target pose (7,).
        q: the arm joints (n,) [rad].
        vi: the arm's dof indices (n,).
        fpar: (gain, lm_damping, posture cost^2 * gain, limit gain, cost (6)).
        arm: (5, n): posture target, posture diagonal, vmax dt, lower, upper bound.
        qp: (2 n + 4, n) receives H (rows 0..n-1), c (n), lo (n+1), hi (n+2), the
            unconstrained minimiser x (n+3); rows n+4.. are scratch.

    Returns:
        :func:`solve_unconstrained`'s state, plus 4 when the state is 0 and ``x`` lies
        within 1e-9 of a bound (:func:`near_bounds`).
    """
    n = q.shape[0]
    H = qp[:n]
    c = qp[n]
    lo = qp[n + 1]
    hi = qp[n + 2]
    x = qp[n + 3]
    frame_qp(
        xpos, xmat, jac[:3], jac[3:], target, fpar[4:10], fpar[0], fpar[1], q, arm[0],
        fpar[2], arm[1], arm[3:5], fpar[3], arm[2], vi, H, c, lo, hi,
    )  # fmt: skip
    state = solve_unconstrained(H, c, lo, hi, x, qp[n + 4 : 2 * n + 4])
    if state == 0 and near_bounds(x, lo, hi):
        return 4
    return state


@_jit
def joint_step(
    dq: np.ndarray,
    joints: np.ndarray,
    dt: float,
    ik_xpos: np.ndarray,
    ik_xmat: np.ndarray,
    pose: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`after_ik` on the packed joint (3, n: q_prev, qd, qdd) and pose buffers."""
    scratch = np.empty(4)
    after_ik(
        dq, joints[0], joints[1], joints[2], dt, ik_xpos, ik_xmat, pose[3:6], pose[9:13],
        pose[6:9], pose[13:17], pose[17:20], pose[21:25], scratch, out,
    )  # fmt: skip


@_jit
def servo_step(
    q_ref: np.ndarray,
    qd_ref: np.ndarray,
    bias: np.ndarray,
    servo: np.ndarray,
    flags: int,
    ctrl: np.ndarray,
    act: np.ndarray,
) -> None:
    """:func:`position_servo` with packed gains (4, n: kv/kp, kp, ctrl low, ctrl high) and
    flags (bit 0: velocity feed-forward, bit 1: bias compensation)."""
    position_servo(
        q_ref, qd_ref, servo[0], bias, servo[1], (flags & 1) != 0, (flags & 2) != 0,
        servo[2], servo[3], ctrl, act,
    )  # fmt: skip


@_jit
def measure_step(
    xpos: np.ndarray,
    xmat: np.ndarray,
    v: np.ndarray,
    dt: float,
    pose: np.ndarray,
    achieved: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`measure` on the packed pose buffer; ``achieved`` (2, 3) gets the linear and
    angular velocity."""
    measure(
        xpos, xmat, v, dt, pose[6:9], pose[13:17], pose[17:20], pose[21:25], pose[3:6],
        pose[9:13], achieved[0], achieved[1], out,
    )  # fmt: skip
