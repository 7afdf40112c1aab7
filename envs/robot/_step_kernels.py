"""Compiled (numba) kernels of the control step around the IK: references, servo, status.

:func:`advance_position` integrates the command into the reference pose and bounds its
lead, :func:`after_ik` updates the joint reference and the IK residuals, the servo
kernels write the actuators' commands, :func:`measure` reads the actual pose and the
step's errors; :func:`pose_step`, :func:`joint_step`, :func:`servo_step` and
:func:`measure_step` are the same on the packed buffers of
:class:`envs.robot.reference.PoseReference` (layout :data:`POSE_SIZE`) and
:class:`envs.robot.reference.JointReference`, which
:class:`envs.robot.controller.CartesianVelocityController` passes (each array argument
costs a dispatch).
"""

from __future__ import annotations

import math

import numpy as np

from envs.robot._lie_kernels import jit, mat2quat, quat_angle, rotation_velocity

__all__ = [
    "POSE_SIZE",
    "advance_position",
    "after_ik",
    "joint_step",
    "measure",
    "measure_step",
    "pose_step",
    "position_servo",
    "servo_step",
    "torque_acceleration",
    "torque_command",
]


@jit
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


@jit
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


@jit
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


@jit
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


@jit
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


@jit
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


POSE_SIZE = 25
"""Layout of :class:`envs.robot.reference.PoseReference`'s buffer: ``p_cmd`` [0:3],
``p_ref`` [3:6], ``p_act`` [6:9], ``quat_ref`` [9:13], ``quat_act`` [13:17], ``p_prev``
[17:20], ``quat_prev`` [21:25]."""


@jit
def pose_step(
    v: np.ndarray, dt: float, pose: np.ndarray, max_lead: float, cos_half: float, target: np.ndarray
) -> int:
    """:func:`advance_position` on the packed pose buffer (see :data:`POSE_SIZE`)."""
    return advance_position(
        v, dt, pose[0:3], pose[3:6], pose[6:9], max_lead, pose[9:13], pose[13:17], cos_half, target
    )


@jit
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


@jit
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


@jit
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
