"""Cartesian-velocity controller: mink differential IK turned into joint commands.

An LMDS policy outputs an end-effector velocity; :class:`CartesianVelocityController`
turns it into joint commands for a 7-DoF arm simulated in MuJoCo, one control step
at a time.

Per control step (``ControllerConfig.control_dt``, 2 ms by default):

1. The desired end-effector pose is integrated from the command
   (``p_ref += v * dt``, ``R_ref = exp(omega * dt) R_ref``), so that position drift
   does not accumulate. The reference may run at most ``max_lead`` [m] /
   ``max_lead_angle`` [rad] ahead of the actual end effector; beyond that it is
   clamped (the command saturates gracefully and the step reports it).
2. mink differential IK moves an IK reference configuration ``q_ref`` towards the
   desired pose: a :class:`mink.FrameTask` on the end-effector site, a small
   :class:`mink.PostureTask` towards ``home``, :class:`mink.ConfigurationLimit`,
   :class:`mink.VelocityLimit` and, when obstacle geoms are given,
   :class:`mink.CollisionAvoidanceLimit`; the QP is solved with DAQP.
3. The joint command follows ``q_ref`` and its velocity ``qd_ref``:

   - ``"position"``: MuJoCo position actuators. Their force is
     ``kp (ctrl - q) - kv qd``: the damping acts on the absolute joint velocity, so
     a moving target lags by ``kv / kp`` seconds. The controller therefore sends
     ``ctrl = q_ref + (kv qd_ref + b(q, qd)) / kp`` which makes the actuator force
     ``kp (q_ref - q) + kv (qd_ref - qd) + b``: a PD servo on the tracking error with
     velocity feed-forward and compensation of the bias forces ``b`` (gravity and
     Coriolis).
   - ``"torque"``: the actuators are turned into motors at construction time and
     the controller applies a joint impedance on ``q_ref`` / ``qd_ref`` plus
     inverse dynamics from pinocchio (``rnea(q, qd, qdd_ref)``: gravity, Coriolis
     and the reference acceleration), recomputed at every physics step.

4. MuJoCo advances ``control_dt`` (one or more physics steps) and the step returns a
   :class:`ControlStatus`: commanded and achieved end-effector velocity, tracking
   errors, saturation flags and the IK solve time.

The controller works on any ``mujoco.MjModel`` holding the arm; names are passed in
(prefixed ones, such as ``arm/joint1`` from ``dm_control.mjcf`` composition, work).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import mink
import mujoco
import numpy as np
import numpy.typing as npt

from envs.exceptions import ConfigError, InvalidCommandError, UnknownNameError
from envs.robot._util import as_index, norm3
from envs.robot.actuation import JointActuation
from envs.robot.controller_config import MODES, ControllerConfig, ControlStatus
from envs.robot.ik import DifferentialIK
from envs.robot.obstacle_limit import obstacle_limit
from envs.robot.workspace import WORKSPACES, WorkspaceBox

__all__ = [
    "MODES",
    "WORKSPACES",
    "CartesianVelocityController",
    "ControlStatus",
    "ControllerConfig",
    "WorkspaceBox",
]

_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def _check_vector(value: npt.ArrayLike, name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidCommandError(f"{name} must be a numeric array of shape (3,): {exc}") from None
    if arr.shape != (3,):
        raise InvalidCommandError(f"{name} must have shape (3,); got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidCommandError(f"{name} must be finite; got {arr.tolist()}")
    return arr


class CartesianVelocityController:
    """Turns end-effector velocity commands into joint commands (mink differential IK).

    The controller owns the arm's actuators: at construction it sets the position
    gains (``"position"`` mode, see ``ControllerConfig.position_bandwidth``) or converts the
    actuators to motors (``"torque"`` mode) in ``model``. Call :meth:`reset` after
    the simulation state is reset, then :meth:`step` once per control period; each
    step writes ``data.ctrl`` for the arm's actuators and advances the physics by
    ``config.control_dt``.

    Example:

    .. code-block:: python

        ctrl = CartesianVelocityController(
            model, data,
            joint_names=[f"arm/joint{i}" for i in range(1, 8)],
            actuator_names=[f"arm/actuator{i}" for i in range(1, 8)],
            site_name="arm/attachment_site",
            home_q=home,
            obstacle_geoms=["table"],
        )
        ctrl.reset()
        status = ctrl.step(np.array([0.1, 0.0, 0.0]))  # 10 cm/s along world x

    Args:
        model: MuJoCo model holding the arm (and possibly a scene around it).
        data: Its data (the simulation state the controller drives).
        joint_names: The arm's 7 hinge (or slide) joints, base to flange.
        actuator_names: One actuator per joint, same order.
        site_name: End-effector site.
        home_q: Posture-task target, shape (7,), [rad]. Default: keyframe ``home``
            (or ``<prefix>home``) when the model has one, else the joints' ``qpos0``.
        obstacle_geoms: Geoms (table, obstacles) the arm must keep away from; empty
            disables collision avoidance.
        arm_geoms: The arm's geoms used for collision avoidance. Default: every
            colliding geom on the bodies the arm joints move.
        pinocchio_model: The arm's pinocchio model in MuJoCo's world frame (joints in
            the same order). Required in ``"torque"`` mode; in ``"position"`` mode it
            provides the bias compensation (else MuJoCo's ``qfrc_bias`` is used).
        torque_limits: Motor torque limits in ``"torque"`` mode, shape (7,),
            [N m]. Default: the actuators' ``forcerange`` (must then be set).
        velocity_limits: The joints' speed limits, shape (7,), [rad/s], used by the
            VelocityLimit unless ``config.max_joint_velocity`` is set.
        config: Controller settings.

    Raises:
        UnknownNameError: A joint, actuator, site, geom or keyframe name is unknown.
        ConfigError: Inconsistent arguments (sizes, joint types, missing torque
            limits or pinocchio model, control_dt not a multiple of the timestep).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        joint_names: Sequence[str],
        actuator_names: Sequence[str],
        site_name: str,
        home_q: npt.ArrayLike | None = None,
        obstacle_geoms: Sequence[str] = (),
        arm_geoms: Sequence[str] | None = None,
        pinocchio_model: Any | None = None,
        torque_limits: npt.ArrayLike | None = None,
        velocity_limits: npt.ArrayLike | None = None,
        config: ControllerConfig | None = None,
    ) -> None:
        self.config = cfg = config if config is not None else ControllerConfig()
        self.model = model
        self.data = data
        n = len(joint_names)
        if n == 0 or len(actuator_names) != n:
            raise ConfigError(
                f"need one actuator per joint; got {n} joints and {len(actuator_names)} actuators"
            )
        self.n_joints = n
        self.joint_names = tuple(joint_names)
        self.actuator_names = tuple(actuator_names)
        self.site_name = site_name

        self._jnt_ids = np.array(
            [self._name2id(mujoco.mjtObj.mjOBJ_JOINT, j, "joint") for j in joint_names]
        )
        for j, jid in zip(joint_names, self._jnt_ids, strict=True):
            if int(model.jnt_type[jid]) not in (
                int(mujoco.mjtJoint.mjJNT_HINGE),
                int(mujoco.mjtJoint.mjJNT_SLIDE),
            ):
                raise ConfigError(f"joint {j!r} must be a hinge or slide joint")
        self._qadr = model.jnt_qposadr[self._jnt_ids].copy()
        self._vadr = model.jnt_dofadr[self._jnt_ids].copy()
        self._act_ids = np.array(
            [self._name2id(mujoco.mjtObj.mjOBJ_ACTUATOR, a, "actuator") for a in actuator_names]
        )
        for a, aid, jid in zip(actuator_names, self._act_ids, self._jnt_ids, strict=True):
            if int(model.actuator_trntype[aid]) != int(mujoco.mjtTrn.mjTRN_JOINT) or int(
                model.actuator_trnid[aid, 0]
            ) != int(jid):
                raise ConfigError(f"actuator {a!r} must drive joint {model.joint(jid).name!r}")
        self._site_id = self._name2id(mujoco.mjtObj.mjOBJ_SITE, site_name, "site")
        # Index objects for the hot path: slices (views) when the ids are contiguous.
        self._qi = as_index(self._qadr)
        self._vi = as_index(self._vadr)
        self._ai = as_index(self._act_ids)

        nsub = cfg.control_dt / model.opt.timestep
        self._n_substeps = round(nsub)
        if self._n_substeps < 1 or abs(nsub - self._n_substeps) > 1e-6:
            raise ConfigError(
                f"control_dt {cfg.control_dt} s must be an integer multiple of the model "
                f"timestep {model.opt.timestep} s"
            )
        self._dt = cfg.control_dt

        self.home_q = self._resolve_home(home_q)

        self._actuation = JointActuation(
            model,
            data,
            cfg,
            actuator_ids=self._act_ids,
            qadr=self._qadr,
            vadr=self._vadr,
            home_q=self.home_q,
            pinocchio_model=pinocchio_model,
            torque_limits=torque_limits,
            n_substeps=self._n_substeps,
        )
        if cfg.mode == "torque":
            self.torque_limits = self._actuation.torque_limits

        # ---- mink IK problem (created once; reused every step) ----
        obstacles = [self._name2id(mujoco.mjtObj.mjOBJ_GEOM, g, "geom") for g in obstacle_geoms]
        arm = (
            None
            if arm_geoms is None or not obstacles
            else [self._name2id(mujoco.mjtObj.mjOBJ_GEOM, g, "geom") for g in arm_geoms]
        )
        self.ik = DifferentialIK(
            model,
            cfg,
            joint_names=joint_names,
            joint_ids=self._jnt_ids,
            qadr=self._qadr,
            vadr=self._vadr,
            site_name=site_name,
            home_q=self.home_q,
            velocity_limits=velocity_limits,
            collision_limit=obstacle_limit(model, cfg, self._jnt_ids, obstacles, arm),
        )
        self.velocity_limits = self.ik.velocity_limits.copy()
        self._cos_half_lead = math.cos(0.5 * cfg.max_lead_angle)

        # State (set by reset()).
        self._p_ref = np.zeros(3)
        self._quat_ref = np.array([1.0, 0.0, 0.0, 0.0])
        self._p_cmd = np.zeros(3)
        self._p_act = np.zeros(3)
        self._quat_act = np.array([1.0, 0.0, 0.0, 0.0])
        self._qd_ref = np.zeros(n)
        self._qdd_ref = np.zeros(n)
        self._q_ref_prev = np.zeros(n)
        self._target = None
        self._zero3 = np.zeros(3)
        self._tmp_quat = np.empty(4)
        self._tmp_quat2 = np.empty(4)
        self._tmp_quat3 = np.empty(4)
        self._p_prev = np.zeros(3)
        self._quat_prev = np.zeros(4)
        self._tmp_vec = np.empty(3)
        self._tmp_vec2 = np.empty(3)
        self._tmp_vec3 = np.empty(3)
        self._tmp_joint = np.empty(n)
        self._reset_done = False

    # ------------------------------------------------------------------ setup

    @classmethod
    def from_scene(
        cls,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        names: Any,
        *,
        config: ControllerConfig | None = None,
        avoid: Sequence[str] | None = None,
    ) -> CartesianVelocityController:
        """Build the controller for a scene composed by :func:`envs.robot.scene.build_scene`.

        Takes the prefixed names, the arm's home pose, velocity limits and pinocchio
        model (placed at the scene's base pose) from the arm's spec.

        Args:
            model: The compiled scene.
            data: Its data.
            names: The scene's :class:`envs.robot.scene.SceneNames`.
            config: Controller settings.
            avoid: Geoms to keep away from. Default: the table and the obstacles (not
                the polishing surface, which the tool must touch).

        Returns:
            The controller (call :meth:`reset` before stepping).
        """
        from envs.robot.arms import (  # (lazy: arms imports pinocchio models)
            arm_spec,
            pinocchio_model,
        )

        spec = arm_spec(names.arm)
        if avoid is None:
            avoid = tuple(names.table_geoms) + tuple(names.obstacle_geoms)
        return cls(
            model,
            data,
            joint_names=names.joints,
            actuator_names=names.actuators,
            site_name=names.site,
            home_q=spec.home_q,
            obstacle_geoms=avoid,
            arm_geoms=names.arm_collision_geoms,
            pinocchio_model=pinocchio_model(names.arm, base_pose=names.base_pose),
            velocity_limits=spec.velocity_limits,
            config=config,
        )

    def _name2id(self, obj: mujoco.mjtObj, name: str, kind: str) -> int:
        idx = mujoco.mj_name2id(self.model, obj, name)
        if idx < 0:
            count = {
                "joint": self.model.njnt,
                "actuator": self.model.nu,
                "site": self.model.nsite,
                "geom": self.model.ngeom,
                "keyframe": self.model.nkey,
            }[kind]
            names = [mujoco.mj_id2name(self.model, obj, i) or f"<{i}>" for i in range(count)]
            shown = ", ".join(names[:30]) + (" ..." if len(names) > 30 else "")
            raise UnknownNameError(f"unknown {kind} {name!r}; available: {shown}")
        return idx

    def _resolve_home(self, home_q: npt.ArrayLike | None) -> np.ndarray:
        n = self.n_joints
        if home_q is not None:
            q = np.asarray(home_q, dtype=float)
            if q.shape != (n,) or not np.all(np.isfinite(q)):
                raise ConfigError(f"home_q must be finite with shape ({n},); got {q.shape}")
            return q.copy()
        prefix = self.joint_names[0][: -len("joint1")] if self.joint_names[0].endswith("1") else ""
        for key in (f"{prefix}home", "home"):
            kid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, key)
            if kid >= 0:
                return self.model.key_qpos[kid, self._qadr].copy()
        return self.model.qpos0[self._qadr].copy()

    @property
    def q_ref(self) -> np.ndarray:
        """The IK reference configuration of the arm joints, shape (7,), [rad] (copy)."""
        return self.ik.conf.data.qpos[self._qadr].copy()

    @property
    def qd_ref(self) -> np.ndarray:
        """The IK reference joint velocity of the last step, shape (7,), [rad/s]."""
        return self._qd_ref.copy()

    @property
    def reference_position(self) -> np.ndarray:
        """Desired end-effector position (integrated, lead-bounded), shape (3,), [m]."""
        return self._p_ref.copy()

    @property
    def reference_quaternion(self) -> np.ndarray:
        """Desired end-effector orientation as a unit quaternion (w, x, y, z)."""
        return self._quat_ref.copy()

    @property
    def commanded_position(self) -> np.ndarray:
        """Start position plus the integral of every command since reset, (3,), [m].

        Unlike :attr:`reference_position` it is never clamped: the distance to the
        actual end effector is the position drift against the integrated command.
        """
        return self._p_cmd.copy()

    @property
    def ee_position(self) -> np.ndarray:
        """Actual end-effector position, shape (3,), [m]."""
        return self._p_act.copy()

    @property
    def ee_quaternion(self) -> np.ndarray:
        """Actual end-effector orientation (w, x, y, z)."""
        return self._quat_act.copy()

    @property
    def joint_lower(self) -> np.ndarray:
        """Joint lower bounds the IK keeps (range plus margin), shape (7,), [rad]."""
        return self.ik.q_lower.copy()

    @property
    def joint_upper(self) -> np.ndarray:
        """Joint upper bounds the IK keeps (range minus margin), shape (7,), [rad]."""
        return self.ik.q_upper.copy()

    def reset(self) -> None:
        """Start a new episode from the current simulation state.

        Reads the arm's joint positions from ``data`` (reset it first, e.g. to the
        ``home`` keyframe), sets the IK reference to them (clipped into the joint
        limits) and the desired pose to the current end-effector pose; the
        orientation at reset is held until an angular velocity is commanded.
        """
        model, data = self.model, self.data
        mujoco.mj_forward(model, data)
        conf_q = data.qpos.copy()
        conf_q[self._qadr] = np.clip(data.qpos[self._qadr], self.ik.q_lower, self.ik.q_upper)
        self.ik.conf.update(conf_q)
        posture = data.qpos.copy()
        posture[self._qadr] = self.home_q
        self.ik.posture_task.set_target(posture)
        self._read_actual()
        self._p_ref[:] = self._p_act
        self._p_cmd[:] = self._p_act
        self._quat_ref[:] = self._quat_act
        self.ik.frame_task.set_target(
            mink.SE3(wxyz_xyz=np.concatenate([self._quat_ref, self._p_ref]))
        )
        self._target = self.ik.frame_task.transform_target_to_world.wxyz_xyz
        self._qd_ref[:] = 0.0
        self._qdd_ref[:] = 0.0
        self._q_ref_prev[:] = conf_q[self._qadr]
        self._actuation.reset(conf_q[self._qadr])
        self._reset_done = True

    def step(
        self,
        linear_velocity: npt.ArrayLike,
        angular_velocity: npt.ArrayLike | None = None,
    ) -> ControlStatus:
        """Run one control period: IK, joint command, physics.

        Args:
            linear_velocity: Desired end-effector velocity in the world frame, shape
                (3,), [m/s].
            angular_velocity: Desired angular velocity in the world frame, shape (3,),
                [rad/s]. None holds the current reference orientation.

        Returns:
            The step's :class:`ControlStatus`.

        Raises:
            InvalidCommandError: A command is not a finite array of shape (3,).
            RuntimeError: :meth:`reset` was not called first.
        """
        v = _check_vector(linear_velocity, "linear_velocity")
        if angular_velocity is None:
            w = self._zero3
        else:
            w = _check_vector(angular_velocity, "angular_velocity")
        if not self._reset_done:
            raise RuntimeError("call reset() before step()")
        cfg, dt = self.config, self._dt
        sid = self._site_id

        # 1. Integrate the desired pose and bound its lead over the actual pose.
        step_p = np.multiply(v, dt, out=self._tmp_vec2)
        self._p_cmd += step_p
        self._p_ref += step_p
        if angular_velocity is not None:
            dquat = self._tmp_quat
            dquat[:] = _IDENTITY_QUAT
            mujoco.mju_quatIntegrate(dquat, w, dt)
            mujoco.mju_mulQuat(self._tmp_quat2, dquat, self._quat_ref)
            mujoco.mju_normalize4(self._tmp_quat2)
            self._quat_ref[:] = self._tmp_quat2
        lead_clamped = self._clamp_lead()

        # 2. Differential IK on the reference configuration.
        target = self._target
        target[:4] = self._quat_ref
        target[4:] = self._p_ref
        t0 = time.perf_counter()
        dq, solver_failed, limit_active = self.ik.solve()
        ik_time = time.perf_counter() - t0
        conf = self.ik.conf
        q_prev = self._q_ref_prev
        q_prev[:] = conf.data.qpos[self._qi]
        conf.integrate_inplace(dq, 1.0)
        qd_ref = np.divide(dq[self._vi], dt, out=self._tmp_joint)
        np.subtract(qd_ref, self._qd_ref, out=self._qdd_ref)
        self._qdd_ref /= dt
        self._qd_ref[:] = qd_ref
        vec = self._tmp_vec2
        ik_residual = norm3(np.subtract(conf.data.site_xpos[sid], self._p_ref, out=vec))
        ik_angle = self._angle_to_ref(conf.data.site_xmat[sid])

        # 3. Joint command and physics.
        p_before, quat_before = self._p_prev, self._quat_prev
        p_before[:] = self._p_act
        quat_before[:] = self._quat_act
        self._actuation.step(q_prev, self._qd_ref, self._qdd_ref)

        # 4. Measure.
        self._read_actual()
        achieved_v = self._p_act - p_before
        achieved_v /= dt
        achieved_w = np.empty(3)
        self._rotation_vector(self._quat_act, quat_before, achieved_w)
        achieved_w /= dt
        orientation_error = self._angle_to_ref(self.data.site_xmat[sid])
        saturated = (
            lead_clamped
            or solver_failed
            or ik_residual > cfg.saturation_position_tolerance
            or ik_angle > cfg.saturation_angle_tolerance
        )
        velocity_error = norm3(np.subtract(achieved_v, v, out=vec))
        position_error = norm3(np.subtract(self._p_ref, self._p_act, out=vec))
        return ControlStatus(
            float(self.data.time),
            v.copy(),
            achieved_v,
            w.copy(),
            achieved_w,
            velocity_error,
            position_error,
            orientation_error,
            saturated,
            lead_clamped,
            ik_residual,
            limit_active,
            solver_failed,
            ik_time,
        )

    # ------------------------------------------------------------------ internals

    def _read_actual(self) -> None:
        """Bring the simulation's kinematics up to date and read the site pose."""
        mujoco.mj_kinematics(self.model, self.data)
        self._p_act[:] = self.data.site_xpos[self._site_id]
        mujoco.mju_mat2Quat(self._quat_act, self.data.site_xmat[self._site_id])

    def _angle_to_ref(self, xmat: np.ndarray) -> float:
        """Angle between the desired orientation and a rotation matrix, in [rad]."""
        q = self._tmp_quat
        mujoco.mju_mat2Quat(q, xmat)
        dot = abs(float(q @ self._quat_ref))
        return 2.0 * math.acos(dot) if dot < 1.0 else 0.0

    def _rotation_vector(
        self, quat_to: np.ndarray, quat_from: np.ndarray, out: np.ndarray
    ) -> float:
        """World-frame rotation vector r with exp(r) * R_from = R_to; returns |r|."""
        inv = self._tmp_quat2
        mujoco.mju_negQuat(inv, quat_from)
        diff = self._tmp_quat3
        mujoco.mju_mulQuat(diff, quat_to, inv)
        mujoco.mju_quat2Vel(out, diff, 1.0)
        return norm3(out)

    def _clamp_lead(self) -> bool:
        cfg = self.config
        clamped = False
        d = np.subtract(self._p_ref, self._p_act, out=self._tmp_vec3)
        dist = norm3(d)
        if dist > cfg.max_lead:
            d *= cfg.max_lead / dist
            np.add(self._p_act, d, out=self._p_ref)
            clamped = True
        dot = abs(float(self._quat_ref @ self._quat_act))
        if dot < self._cos_half_lead:  # angle > max_lead_angle
            r = self._tmp_vec
            angle = self._rotation_vector(self._quat_ref, self._quat_act, r)
            dquat = self._tmp_quat
            mujoco.mju_axisAngle2Quat(dquat, r / angle, cfg.max_lead_angle)
            mujoco.mju_mulQuat(self._quat_ref, dquat, self._quat_act)
            mujoco.mju_normalize4(self._quat_ref)
            clamped = True
        return clamped
