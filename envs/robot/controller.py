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
(prefixed ones, such as ``arm/joint1`` from ``dm_control.mjcf`` composition, work) and
resolved once (:mod:`envs.robot.binding`). The desired pose and the joint reference of
steps 1 to 3 live in :mod:`envs.robot.reference`. Example:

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

from envs.exceptions import ConfigError, InvalidCommandError, StateError
from envs.robot import _step_kernels as _kernels
from envs.robot.actuation import JointActuation
from envs.robot.binding import bind_arm, geom_ids, resolve_home, scene_arguments
from envs.robot.controller_config import MODES, ControllerConfig, ControlStatus
from envs.robot.ik import DifferentialIK
from envs.robot.obstacle_limit import obstacle_limit
from envs.robot.reference import JointReference, PoseReference
from envs.robot.workspace import WORKSPACES, WorkspaceBox

__all__ = [
    "MODES",
    "WORKSPACES",
    "CartesianVelocityController",
    "ControlStatus",
    "ControllerConfig",
    "WorkspaceBox",
]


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


def _command(v: npt.ArrayLike) -> np.ndarray:
    """``v`` itself when it is a finite float64 array of shape (3,) (the hot path), else
    :func:`_check_vector`'s conversion or error."""
    if (
        type(v) is np.ndarray
        and v.dtype == np.float64
        and v.shape == (3,)
        and math.isfinite(v[0])
        and math.isfinite(v[1])
        and math.isfinite(v[2])
    ):
        return v
    return _check_vector(v, "linear_velocity")


def _substeps(control_dt: float, timestep: float) -> int:
    """Physics steps per control period; control_dt must be a multiple of the timestep."""
    nsub = control_dt / timestep
    n_substeps = round(nsub)
    if n_substeps < 1 or abs(nsub - n_substeps) > 1e-6:
        raise ConfigError(
            f"control_dt {control_dt} s must be an integer multiple of the model "
            f"timestep {timestep} s"
        )
    return n_substeps


class CartesianVelocityController:
    """Turns end-effector velocity commands into joint commands (mink differential IK).

    The controller owns the arm's actuators: at construction it sets the position
    gains (``"position"`` mode, see ``ControllerConfig.position_bandwidth``) or converts the
    actuators to motors (``"torque"`` mode) in ``model``. Call :meth:`reset` after
    the simulation state is reset, then :meth:`step` once per control period; each
    step writes ``data.ctrl`` for the arm's actuators and advances the physics by
    ``config.control_dt``.

    See the module docstring for an example.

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
        arm = self._arm = bind_arm(model, joint_names, actuator_names, site_name)
        self.n_joints = n = arm.n_joints
        self.joint_names, self.actuator_names = arm.joint_names, arm.actuator_names
        self.site_name = site_name
        # Hot-path indices: slices (views) when the addresses are contiguous.
        self._qadr, self._qi, self._vi, self._site_id = arm.qadr, arm.qi, arm.vi, arm.site_id

        self._n_substeps = _substeps(cfg.control_dt, model.opt.timestep)
        self._dt = cfg.control_dt

        self.home_q = resolve_home(model, arm, home_q)

        self._actuation = JointActuation(
            model,
            data,
            cfg,
            actuator_ids=arm.actuator_ids,
            qadr=arm.qadr,
            vadr=arm.vadr,
            home_q=self.home_q,
            pinocchio_model=pinocchio_model,
            torque_limits=torque_limits,
            n_substeps=self._n_substeps,
        )
        if cfg.mode == "torque":
            self.torque_limits = self._actuation.torque_limits

        # ---- mink IK problem (created once; reused every step) ----
        obstacles = geom_ids(model, obstacle_geoms)
        arm_ids = None if arm_geoms is None or not obstacles else geom_ids(model, arm_geoms)
        self.ik = DifferentialIK(
            model,
            cfg,
            joint_names=arm.joint_names,
            joint_ids=arm.joint_ids,
            qadr=arm.qadr,
            vadr=arm.vadr,
            site_name=site_name,
            home_q=self.home_q,
            velocity_limits=velocity_limits,
            collision_limit=obstacle_limit(model, cfg, arm.joint_ids, obstacles, arm_ids),
        )
        self.velocity_limits = self.ik.velocity_limits.copy()

        # State (set by reset()).
        self._pose = PoseReference(cfg)
        self._joints = JointReference(n)
        self._target = None
        self._zero3 = np.zeros(3)
        self._reset_done = False
        # Hot-path views into the simulation state and the IK configuration.
        cdata = self.ik.conf.data
        self._c_qpos = cdata.qpos
        self._c_site_xpos = cdata.site_xpos[self._site_id]
        self._c_site_xmat = cdata.site_xmat[self._site_id]
        self._site_xpos = data.site_xpos[self._site_id]
        self._site_xmat = data.site_xmat[self._site_id]
        self._out = np.empty(3)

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
        model (placed at the scene's base pose) from the arm's spec
        (:func:`envs.robot.binding.scene_arguments`).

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
        return cls(model, data, **scene_arguments(names, avoid), config=config)

    @property
    def q_ref(self) -> np.ndarray:
        """The IK reference configuration of the arm joints, shape (7,), [rad] (copy)."""
        return self.ik.conf.data.qpos[self._qadr].copy()

    @property
    def qd_ref(self) -> np.ndarray:
        """The IK reference joint velocity of the last step, shape (7,), [rad/s]."""
        return self._joints.qd.copy()

    @property
    def reference_position(self) -> np.ndarray:
        """Desired end-effector position (integrated, lead-bounded), shape (3,), [m]."""
        return self._pose.p_ref.copy()

    @property
    def reference_quaternion(self) -> np.ndarray:
        """Desired end-effector orientation as a unit quaternion (w, x, y, z)."""
        return self._pose.quat_ref.copy()

    @property
    def commanded_position(self) -> np.ndarray:
        """Start position plus the integral of every command since reset, (3,), [m].

        Unlike :attr:`reference_position` it is never clamped: the distance to the
        actual end effector is the position drift against the integrated command.
        """
        return self._pose.p_cmd.copy()

    @property
    def ee_position(self) -> np.ndarray:
        """Actual end-effector position, shape (3,), [m]."""
        return self._pose.p_act.copy()

    @property
    def ee_quaternion(self) -> np.ndarray:
        """Actual end-effector orientation (w, x, y, z)."""
        return self._pose.quat_act.copy()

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
        pose = self._pose
        pose.read_actual(model, data, self._site_id)
        pose.reset()
        self.ik.frame_task.set_target(
            mink.SE3(wxyz_xyz=np.concatenate([pose.quat_ref, pose.p_ref]))
        )
        self._target = self.ik.frame_task.transform_target_to_world.wxyz_xyz
        self._joints.reset(conf_q[self._qadr])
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
            StateError: :meth:`reset` was not called first.
        """
        v = _command(linear_velocity)
        w = None
        if angular_velocity is not None:
            w = _check_vector(angular_velocity, "angular_velocity")
        if not self._reset_done:
            raise StateError("call reset() before step()")
        cfg, dt = self.config, self._dt
        pose, joints = self._pose, self._joints
        model, data = self.model, self.data
        target = self._target
        out = self._out

        # 1. Integrate the desired pose and bound its lead over the actual pose.
        lead_clamped = pose.advance_target(v, w, dt, target)

        # 2. Differential IK on the reference configuration.
        ik = self.ik
        t0 = time.perf_counter()
        dq, solver_failed, limit_active = ik.solve()
        ik_time = time.perf_counter() - t0
        joints.q_prev[:] = self._c_qpos[self._qi]
        ik.integrate(dq)
        _kernels.joint_step(
            dq[self._vi], joints.buf, dt, self._c_site_xpos, self._c_site_xmat, pose.buf, out
        )
        ik_residual = float(out[0])
        ik_angle = float(out[1])

        # 3. Joint command and physics.
        self._actuation.step(joints.q_prev, joints.qd, joints.qdd)

        # 4. Measure.
        mujoco.mj_kinematics(model, data)
        achieved = np.empty((2, 3))
        _kernels.measure_step(self._site_xpos, self._site_xmat, v, dt, pose.buf, achieved, out)
        achieved_v, achieved_w = achieved[0], achieved[1]
        saturated = (
            lead_clamped
            or solver_failed
            or ik_residual > cfg.saturation_position_tolerance
            or ik_angle > cfg.saturation_angle_tolerance
        )
        return ControlStatus(
            float(data.time),
            v.copy(),
            achieved_v,
            self._zero3.copy() if w is None else w.copy(),
            achieved_w,
            float(out[0]),
            float(out[1]),
            float(out[2]),
            saturated,
            lead_clamped,
            ik_residual,
            limit_active,
            solver_failed,
            ik_time,
        )
