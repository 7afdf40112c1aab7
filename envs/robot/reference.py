"""The references the controller follows: the end-effector pose and the joint trajectory.

:class:`PoseReference`: each control step :meth:`PoseReference.advance` integrates the
command (``p_ref += v * dt``, ``R_ref = exp(omega * dt) R_ref``) and bounds the
reference's lead over the actual end effector to ``max_lead`` [m] / ``max_lead_angle``
[rad] (:class:`envs.robot.controller_config.ControllerConfig`). The unclamped integral
of the commands, ``p_cmd``, is kept beside it to measure drift.

:class:`JointReference`: the IK reference configuration's step (the configuration
before it, its velocity and acceleration), which the actuation follows.

All buffers are allocated once; the methods work in place.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from envs.robot import _step_kernels
from envs.robot._util import norm3
from envs.robot.controller_config import ControllerConfig

if TYPE_CHECKING:
    import mink

__all__ = ["JointReference", "PoseReference"]

_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


class PoseReference:
    """The desired and the actual end-effector pose (world frame).

    Args:
        config: Controller settings (``max_lead``, ``max_lead_angle`` are read at
            every step).

    Attributes:
        buf: The buffer the attributes below are views of, shape (25,) (layout
            :data:`envs.robot._step_kernels.POSE_SIZE`).
        p_ref: Desired position (integrated, lead-bounded), shape (3,), [m].
        quat_ref: Desired orientation, unit quaternion (w, x, y, z).
        p_cmd: Start position plus the integral of every command since
            :meth:`reset` (never clamped), shape (3,), [m].
        p_act: Actual end-effector position (see :meth:`read_actual`), shape (3,), [m].
        quat_act: Actual orientation (w, x, y, z).
    """

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self.cos_half_lead = math.cos(0.5 * config.max_lead_angle)
        # One buffer, its parts views (the compiled step kernels take the buffer).
        self.buf = buf = np.zeros(25)
        self.p_cmd = buf[0:3]
        self.p_ref = buf[3:6]
        self.p_act = buf[6:9]
        self.quat_ref = buf[9:13]
        self.quat_act = buf[13:17]
        self.p_prev = buf[17:20]
        self.quat_prev = buf[21:25]
        self.quat_ref[0] = 1.0
        self.quat_act[0] = 1.0
        self._tmp_quat = np.empty(4)
        self._tmp_quat2 = np.empty(4)
        self._tmp_quat3 = np.empty(4)
        self._tmp_vec = np.empty(3)
        self._tmp_step = np.empty(3)
        self._tmp_lead = np.empty(3)

    def read_actual(self, model: mujoco.MjModel, data: mujoco.MjData, site_id: int) -> None:
        """Bring the simulation's kinematics up to date and read the site's pose."""
        mujoco.mj_kinematics(model, data)
        self.p_act[:] = data.site_xpos[site_id]
        mujoco.mju_mat2Quat(self.quat_act, data.site_xmat[site_id])

    def hold_actual(self) -> None:
        """Remember the actual pose (before the physics runs), for :meth:`achieved_velocity`."""
        self.p_prev[:] = self.p_act
        self.quat_prev[:] = self.quat_act

    def achieved_velocity(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Mean velocity from the pose held by :meth:`hold_actual` to the actual one.

        Args:
            dt: The time between the two poses in [s].

        Returns:
            Linear velocity, shape (3,), [m/s], and angular velocity (world frame),
            shape (3,), [rad/s] (new arrays).
        """
        achieved_v = self.p_act - self.p_prev
        achieved_v /= dt
        achieved_w = np.empty(3)
        self.rotation_vector(self.quat_act, self.quat_prev, achieved_w)
        achieved_w /= dt
        return achieved_v, achieved_w

    def reset(self) -> None:
        """Set the desired pose and the command integral to the actual pose."""
        self.p_ref[:] = self.p_act
        self.p_cmd[:] = self.p_act
        self.quat_ref[:] = self.quat_act

    def advance(self, v: np.ndarray, w: np.ndarray | None, dt: float) -> bool:
        """Integrate one command and bound the lead over the actual pose.

        Args:
            v: Linear velocity, shape (3,), [m/s].
            w: Angular velocity, shape (3,), [rad/s]; None holds the orientation.
            dt: Control period in [s].

        Returns:
            True when the reference was clamped to the lead bounds.
        """
        step_p = np.multiply(v, dt, out=self._tmp_step)
        self.p_cmd += step_p
        self.p_ref += step_p
        if w is not None:
            dquat = self._tmp_quat
            dquat[:] = _IDENTITY_QUAT
            mujoco.mju_quatIntegrate(dquat, w, dt)
            mujoco.mju_mulQuat(self._tmp_quat2, dquat, self.quat_ref)
            mujoco.mju_normalize4(self._tmp_quat2)
            self.quat_ref[:] = self._tmp_quat2
        return self._clamp_lead()

    def advance_target(
        self, v: np.ndarray, w: np.ndarray | None, dt: float, target: np.ndarray
    ) -> bool:
        """:meth:`advance`, then write the reference pose into the IK ``target`` (7,):
        quaternion (w, x, y, z), position [m]. Without ``w``, in one compiled call.

        Returns:
            True when the reference was clamped to the lead bounds.
        """
        if w is not None:
            clamped = self.advance(v, w, dt)
            target[:4] = self.quat_ref
            target[4:] = self.p_ref
            return clamped
        cfg = self.config
        flags = _step_kernels.pose_step(v, dt, self.buf, cfg.max_lead, self.cos_half_lead, target)
        if flags & 2:
            self.clamp_orientation()
            target[:4] = self.quat_ref
        return flags != 0

    def angle_to(self, xmat: np.ndarray) -> float:
        """Angle between the desired orientation and a rotation matrix (9,), in [rad]."""
        q = self._tmp_quat
        mujoco.mju_mat2Quat(q, xmat)
        dot = abs(float(q @ self.quat_ref))
        return 2.0 * math.acos(dot) if dot < 1.0 else 0.0

    def rotation_vector(self, quat_to: np.ndarray, quat_from: np.ndarray, out: np.ndarray) -> float:
        """World-frame rotation vector r with exp(r) * R_from = R_to; returns |r|.

        Args:
            quat_to: Unit quaternion (w, x, y, z).
            quat_from: Unit quaternion (w, x, y, z).
            out: Receives r, shape (3,), [rad].
        """
        inv = self._tmp_quat2
        mujoco.mju_negQuat(inv, quat_from)
        diff = self._tmp_quat3
        mujoco.mju_mulQuat(diff, quat_to, inv)
        mujoco.mju_quat2Vel(out, diff, 1.0)
        return norm3(out)

    def _clamp_lead(self) -> bool:
        cfg = self.config
        clamped = False
        d = np.subtract(self.p_ref, self.p_act, out=self._tmp_lead)
        dist = norm3(d)
        if dist > cfg.max_lead:
            d *= cfg.max_lead / dist
            np.add(self.p_act, d, out=self.p_ref)
            clamped = True
        dot = abs(float(self.quat_ref @ self.quat_act))
        if dot < self.cos_half_lead:  # angle > max_lead_angle
            self.clamp_orientation()
            clamped = True
        return clamped

    def clamp_orientation(self) -> None:
        """Pull the desired orientation back to ``max_lead_angle`` from the actual one."""
        r = self._tmp_vec
        angle = self.rotation_vector(self.quat_ref, self.quat_act, r)
        dquat = self._tmp_quat
        mujoco.mju_axisAngle2Quat(dquat, r / angle, self.config.max_lead_angle)
        mujoco.mju_mulQuat(self.quat_ref, dquat, self.quat_act)
        mujoco.mju_normalize4(self.quat_ref)


class JointReference:
    """The IK reference configuration's last step, for the actuation to follow.

    Args:
        n: Number of arm joints.

    Attributes:
        buf: The rows (q_prev, qd, qdd), shape (3, n), of which the attributes below
            are views.
        q_prev: The arm joints of the IK configuration before the step, shape (n,), [rad].
        qd: Reference joint velocity of the step, shape (n,), [rad/s].
        qdd: Reference joint acceleration (change of ``qd`` over the step), shape
            (n,), [rad/s^2].
    """

    def __init__(self, n: int) -> None:
        self.buf = np.zeros((3, n))  # the rows are q_prev, qd, qdd (views)
        self.q_prev = self.buf[0]
        self.qd = self.buf[1]
        self.qdd = self.buf[2]
        self._tmp = np.empty(n)

    def reset(self, q: np.ndarray) -> None:
        """Start at rest at the arm joints ``q``, shape (n,), [rad]."""
        self.qd[:] = 0.0
        self.qdd[:] = 0.0
        self.q_prev[:] = q

    def advance(
        self,
        conf: mink.Configuration,
        dq: np.ndarray,
        qi: slice | np.ndarray,
        vi: slice | np.ndarray,
        dt: float,
    ) -> None:
        """Move the IK configuration by ``dq`` and update the joint reference.

        Args:
            conf: The IK configuration (integrated in place).
            dq: The IK step, shape (nv,), [rad] per control step.
            qi: The arm joints' index in ``qpos``.
            vi: Their index in ``qvel``.
            dt: Control period in [s].
        """
        self.q_prev[:] = conf.data.qpos[qi]
        conf.integrate_inplace(dq, 1.0)
        qd = np.divide(dq[vi], dt, out=self._tmp)
        np.subtract(qd, self.qd, out=self.qdd)
        self.qdd /= dt
        self.qd[:] = qd
