"""Compiled (numba) kernels of the IK step: mink's QP on the arm's dofs and its closed form.

- :func:`frame_qp`: mink's ``FrameTask`` residual and Jacobian (the SE(3) right-minus
  error and ``-jlog(T_tb) J_body``, mink's formulas and epsilon branches), weighted by
  the task's costs and gain, plus the ``PostureTask`` and the damping: the QP objective
  ``(H, c)`` of ``mink.solve_ik`` on the arm's dofs, and its box bounds (mink's
  ``ConfigurationLimit`` and ``VelocityLimit``);
- :func:`solve_unconstrained`: the QP's minimiser when no inequality is active,
  ``H x = -c`` by Cholesky, and whether it lies inside the box; only when it does not
  (or an obstacle row binds) is the QP handed to DAQP (:mod:`envs.robot.ik`);
- :func:`ik_step`: both on packed arguments (each array argument costs a dispatch);
- :func:`sphere_box_broadphase`, :func:`unmoved`: the obstacle broadphase of
  :mod:`envs.robot.obstacle_limit`.

Each is tested against the mink or MuJoCo function it replaces
(``tests/envs/robot/test_kernels.py``).
"""

from __future__ import annotations

import math

import numpy as np

from envs.robot._lie_kernels import EPS, jit, mat2quat, mm3, quat2mat, se3_getq, skew, so3_ljacinv

__all__ = [
    "frame_qp",
    "ik_step",
    "near_bounds",
    "solve_unconstrained",
    "sphere_box_broadphase",
    "unmoved",
]


@jit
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
    if vn >= EPS:
        f = 2.0 * math.atan2(vn, qtb[0]) / vn
        omega[0] = f * qtb[1]
        omega[1] = f * qtb[2]
        omega[2] = f * qtb[3]
    theta = math.sqrt(omega[0] ** 2 + omega[1] ** 2 + omega[2] ** 2)
    t2 = theta * theta
    S = np.empty((3, 3))
    skew(omega, S)
    S2 = mm3(S, S)
    if t2 < EPS:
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
    if e[3] * e[3] + e[4] * e[4] + e[5] * e[5] < EPS:
        for i in range(6):
            Jl[i, i] = 1.0
    else:
        Ji = np.empty((3, 3))
        so3_ljacinv(e[3:], Ji)
        Q = np.empty((3, 3))
        se3_getq(e, Q)
        Jl[:3, :3] = Ji
        Jl[3:, 3:] = Ji
        JQJ = mm3(mm3(Ji, Q), Ji)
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


@jit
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


@jit
def near_bounds(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether any ``x[i]`` lies within 1e-9 of its bound ``lo[i]`` or ``hi[i]``."""
    for i in range(x.shape[0]):
        if x[i] <= lo[i] + 1e-9 or x[i] >= hi[i] - 1e-9:
            return True
    return False


@jit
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


@jit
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


@jit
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
