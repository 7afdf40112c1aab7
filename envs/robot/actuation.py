"""Actuation: the IK reference turned into actuator commands, one physics step at a time.

:class:`JointActuation` owns the arm's actuators. ``"position"`` mode: MuJoCo position
actuators whose gains it sets from the servo bandwidth, with the target
``ctrl = q_ref + (kv qd_ref + b(q, qd)) / kp`` (a PD servo on the tracking error with
velocity feed-forward and bias compensation). ``"torque"`` mode: it turns the actuators
into motors and applies the computed-torque impedance ``tau = M(q) (qdd_ref + kp e +
kd de) + h(q, qd)`` with pinocchio's ``rnea`` (plus the joints' damping).
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio

from envs.exceptions import ConfigError
from envs.robot import _step_kernels as _kernels
from envs.robot._util import as_index
from envs.robot.controller_config import ControllerConfig, per_joint

__all__ = ["JointActuation"]


class JointActuation:
    """Servo or computed-torque actuation of one arm (configures ``model`` on creation).

    Args:
        model: MuJoCo model holding the arm (its actuator parameters are changed).
        data: its data.
        config: controller settings (mode, bandwidths, feed-forward switches).
        actuator_ids: one actuator per joint, base to flange.
        qadr: the joints' ``qpos`` addresses.
        vadr: the joints' dof addresses.
        home_q: the home posture (the servo gains use the mass matrix there), (n,) [rad].
        pinocchio_model: the arm's pinocchio model (required in torque mode; else the
            bias source of the position servo, MuJoCo's ``qfrc_bias`` without it).
        torque_limits: torque mode: motor limits (n,) [N m]; None: the actuators'
            ``forcerange``.
        n_substeps: physics steps per control period.

    Attributes:
        torque_limits: the motor torque limits in torque mode, (n,) [N m].

    Raises:
        ConfigError: missing or inconsistent pinocchio model or torque limits, or
            actuators that are not position actuators in position mode.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        config: ControllerConfig,
        *,
        actuator_ids: np.ndarray,
        qadr: np.ndarray,
        vadr: np.ndarray,
        home_q: np.ndarray,
        pinocchio_model: pinocchio.Model | None,
        torque_limits: npt.ArrayLike | None,
        n_substeps: int,
    ) -> None:
        cfg = self.config = config
        self.model = model
        self.data = data
        self.n_joints = n = len(actuator_ids)
        self.home_q = home_q
        self._act_ids = actuator_ids
        self._qadr = qadr
        self._vadr = vadr
        self._qi = as_index(qadr)
        self._vi = as_index(vadr)
        self._n_substeps = n_substeps
        self._sim_dt = model.opt.timestep
        # Pinocchio model (torque mode; optional bias source in position mode).
        self._pin = pinocchio_model
        self._pin_data = None
        if pinocchio_model is not None:
            if pinocchio_model.nq != n or pinocchio_model.nv != n:
                raise ConfigError(
                    f"pinocchio model must have {n} joints in the arm's order; "
                    f"got nq={pinocchio_model.nq}, nv={pinocchio_model.nv}"
                )
            self._pin_data = pinocchio_model.createData()
        elif cfg.mode == "torque":
            raise ConfigError("mode 'torque' needs the arm's pinocchio_model")
        self._configure(torque_limits)
        # Gains.
        self._torque_kp = cfg.torque_bandwidth**2
        self._torque_kd = 2.0 * cfg.torque_damping_ratio * cfg.torque_bandwidth
        self._dof_damping = model.dof_damping[self._vadr].copy()
        self._tmp_joint = np.empty(n)
        self._tmp_joint2 = np.empty(n)
        self._q_ref = np.empty(n)
        if cfg.mode == "position":  # packed for envs.robot._step_kernels.servo_step
            self._servo = np.stack([self._kv_over_kp, self._kp, self._ctrl_lo, self._ctrl_hi])
            self._servo_flags = int(cfg.velocity_feedforward) | 2 * int(cfg.bias_compensation)
        self._act_arr = np.asarray(actuator_ids, dtype=np.int64)
        # Views into the simulation state (valid for the data's lifetime).
        self._ctrl = data.ctrl
        self._qpos = data.qpos
        self._qvel = data.qvel
        self._qfrc_bias = data.qfrc_bias
        self._contiguous = isinstance(self._qi, slice) and isinstance(self._vi, slice)
        if self._contiguous:
            self._q_view = data.qpos[self._qi]
            self._qd_view = data.qvel[self._vi]

    def reset(self, q: np.ndarray) -> None:
        """Start an episode at the arm joint positions ``q`` (n,) [rad]: in position mode the
        actuators' targets are set to ``q`` (within their control range)."""
        if self.config.mode == "position":
            self.data.ctrl[self._act_ids] = np.clip(q, self._ctrl_lo, self._ctrl_hi)

    def _home_inertia(self) -> np.ndarray:
        """Diagonal of the joint-space mass matrix at home (armature included)."""
        scratch = mujoco.MjData(self.model)
        scratch.qpos[self._qadr] = self.home_q
        mujoco.mj_forward(self.model, scratch)
        mass = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, scratch, mass)
        return np.diag(mass)[self._vadr].copy()

    def _configure(self, torque_limits: npt.ArrayLike | None) -> None:
        model, cfg, ids = self.model, self.config, self._act_ids
        self._gear = model.actuator_gear[ids, 0].copy()
        if cfg.mode == "position":
            kp = kv = None
            if cfg.position_bandwidth is not None:
                inertia = self._home_inertia()
                kp = inertia * cfg.position_bandwidth**2
                kv = inertia * (2.0 * cfg.position_damping_ratio * cfg.position_bandwidth)
            elif cfg.position_kp is not None:
                kp = per_joint("position_kp", cfg.position_kp, self.n_joints)
                kv = per_joint("position_kv", cfg.position_kv, self.n_joints)
            if kp is not None:
                model.actuator_gainprm[ids, :] = 0.0
                model.actuator_gainprm[ids, 0] = kp
                model.actuator_biasprm[ids, :] = 0.0
                model.actuator_biasprm[ids, 1] = -kp
                model.actuator_biasprm[ids, 2] = -kv
                model.actuator_gaintype[ids] = int(mujoco.mjtGain.mjGAIN_FIXED)
                model.actuator_biastype[ids] = int(mujoco.mjtBias.mjBIAS_AFFINE)
                model.actuator_dyntype[ids] = int(mujoco.mjtDyn.mjDYN_NONE)
            kp_model = model.actuator_gainprm[ids, 0]
            ok = (
                (model.actuator_biastype[ids] == int(mujoco.mjtBias.mjBIAS_AFFINE))
                & np.isclose(model.actuator_biasprm[ids, 1], -kp_model)
                & (kp_model > 0)
            )
            if not np.all(ok):
                raise ConfigError(
                    "position mode needs position actuators (gain kp, bias -kp q - kv qd); "
                    "set ControllerConfig.position_bandwidth to configure them"
                )
            # Actuator force is gear * (kp (ctrl - gear q) - kv gear qd) for a joint
            # transmission; with gear 1 (the convention) this is the servo law above.
            self._kp = kp_model.copy()
            self._kv = -model.actuator_biasprm[ids, 2].copy()
            self._kv_over_kp = self._kv / self._kp
            self._ctrl_lo = np.where(
                model.actuator_ctrllimited[ids].astype(bool),
                model.actuator_ctrlrange[ids, 0],
                -np.inf,
            )
            self._ctrl_hi = np.where(
                model.actuator_ctrllimited[ids].astype(bool),
                model.actuator_ctrlrange[ids, 1],
                np.inf,
            )
        else:
            if torque_limits is None:
                if not np.all(model.actuator_forcelimited[ids]):
                    raise ConfigError(
                        "mode 'torque' needs torque_limits, or actuators with a forcerange"
                    )
                limits = np.abs(model.actuator_forcerange[ids]).min(axis=1)
            else:
                limits = np.asarray(torque_limits, dtype=float)
                if limits.shape != (self.n_joints,) or not np.all(limits > 0):
                    raise ConfigError(
                        f"torque_limits must be positive with shape ({self.n_joints},)"
                    )
            model.actuator_gaintype[ids] = int(mujoco.mjtGain.mjGAIN_FIXED)
            model.actuator_biastype[ids] = int(mujoco.mjtBias.mjBIAS_NONE)
            model.actuator_dyntype[ids] = int(mujoco.mjtDyn.mjDYN_NONE)
            model.actuator_gainprm[ids, :] = 0.0
            model.actuator_gainprm[ids, 0] = 1.0
            model.actuator_biasprm[ids, :] = 0.0
            model.actuator_ctrllimited[ids] = 1
            model.actuator_ctrlrange[ids, 0] = -limits / np.abs(self._gear)
            model.actuator_ctrlrange[ids, 1] = limits / np.abs(self._gear)
            self.torque_limits = limits.copy()
            self._ctrl_lo = model.actuator_ctrlrange[ids, 0].copy()
            self._ctrl_hi = model.actuator_ctrlrange[ids, 1].copy()

    def _bias(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None) -> np.ndarray:
        """Inverse dynamics of the arm (pinocchio), or MuJoCo's last qfrc_bias."""
        if self._pin is not None:
            if qdd is None:
                return pinocchio.nonLinearEffects(self._pin, self._pin_data, q, qd)
            return pinocchio.rnea(self._pin, self._pin_data, q, qd, qdd)
        return self._qfrc_bias[self._vi]

    def step(self, q_prev: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray) -> None:
        """Advance the physics by one control period, tracking the IK reference.

        Args:
            q_prev: the reference joint positions at the start of the period, (n,) [rad].
            qd_ref: the reference joint velocity over the period, (n,) [rad/s].
            qdd_ref: the reference joint acceleration, (n,) [rad/s^2] (torque mode).
        """
        model, data, cfg = self.model, self.data, self.config
        sim_dt = self._sim_dt
        position = cfg.mode == "position"
        q_ref = self._q_ref
        for i in range(self._n_substeps):
            # The reference at the start of this physics step (the state's time).
            if i:
                np.multiply(qd_ref, i * sim_dt, out=q_ref)
                q_ref += q_prev
            else:
                q_ref[:] = q_prev
            if self._contiguous:
                q, qd = self._q_view, self._qd_view
            else:
                q, qd = self._qpos[self._qi], self._qvel[self._vi]
            if position:
                # ctrl = q_ref + (kv qd_ref + b) / kp  =>  actuator force
                # kp (q_ref - q) + kv (qd_ref - qd) + b.
                bias = self._bias(q, qd, None) if cfg.bias_compensation else self._tmp_joint
                _kernels.servo_step(
                    q_ref, qd_ref, bias, self._servo, self._servo_flags, self._ctrl, self._act_arr
                )
            else:
                # Computed-torque impedance: tau = M(q) a + h(q, qd) + damping qd with
                # a = qdd_ref + kp (q_ref - q) + kd (qd_ref - qd): one rnea call.
                a = self._tmp_joint2
                _kernels.torque_acceleration(
                    q_ref,
                    q,
                    qd_ref,
                    qd,
                    self._torque_kp,
                    self._torque_kd,
                    qdd_ref,
                    cfg.acceleration_feedforward,
                    a,
                )
                tau = self._bias(q, qd, a)
                _kernels.torque_command(
                    tau,
                    self._dof_damping,
                    qd,
                    self._gear,
                    self._ctrl_lo,
                    self._ctrl_hi,
                    self._ctrl,
                    self._act_arr,
                )
            mujoco.mj_step(model, data)
