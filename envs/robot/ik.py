"""The differential-IK step: mink's tasks and limits, solved by DAQP (or ``mink.solve_ik``).

:class:`DifferentialIK` owns the IK reference configuration ``conf`` and moves it, once
per control step, towards the desired end-effector pose: a :class:`mink.FrameTask` on
the end-effector site, a small :class:`mink.PostureTask` towards ``home``,
:class:`mink.ConfigurationLimit`, :class:`mink.VelocityLimit` and optionally the
obstacle-avoidance limit (:mod:`envs.robot.obstacle_limit`). The ``"box"`` backend hands
the same problem to DAQP with the joint limits as simple bounds; ``"mink"`` calls
:func:`mink.solve_ik` (the reference; both give the same solution).
"""

from __future__ import annotations

from collections.abc import Sequence
from ctypes import c_int

import daqp
import mink
import mujoco
import numpy as np
import numpy.typing as npt

from envs.exceptions import ConfigError
from envs.robot import _ik_kernels as _kernels
from envs.robot._util import as_index
from envs.robot.controller_config import ControllerConfig, per_joint
from envs.robot.obstacle_limit import ObstacleAvoidanceLimit

__all__ = ["DifferentialIK"]

_NO_BOUND = 1e30  # DAQP's "no bound".
_DEFAULT_VMAX = 2.0  # [rad/s], when neither the config nor the arm gives limits


class DifferentialIK:
    """The IK problem of one arm, built once and solved every control step.

    Args:
        model: MuJoCo model holding the arm.
        config: controller settings (costs, gains, margins, backend).
        joint_names: the arm's joints, base to flange.
        joint_ids: their joint ids.
        qadr: their ``qpos`` addresses.
        vadr: their dof addresses.
        site_name: the end-effector site.
        home_q: posture-task target, shape (n,), [rad].
        velocity_limits: joint speed limits, shape (n,), [rad/s], used unless
            ``config.max_joint_velocity`` is set; None: 2 rad/s.
        collision_limit: the obstacle-avoidance limit, or None.

    Attributes:
        conf: the IK reference configuration (:class:`mink.Configuration`).
        frame_task, posture_task: the mink tasks.
        collision_limit: the obstacle-avoidance limit, or None.
        q_lower, q_upper: joint bounds the IK keeps, shape (n,), [rad].
        velocity_limits: the joint speed limits in use, shape (n,), [rad/s].

    Raises:
        ConfigError: ``velocity_limits`` is not positive with shape (n,).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        config: ControllerConfig,
        *,
        joint_names: Sequence[str],
        joint_ids: np.ndarray,
        qadr: np.ndarray,
        vadr: np.ndarray,
        site_name: str,
        home_q: np.ndarray,
        velocity_limits: npt.ArrayLike | None,
        collision_limit: ObstacleAvoidanceLimit | None,
    ) -> None:
        cfg = self.config = config
        n = len(joint_names)
        self._jnt_ids = joint_ids
        self._qadr = qadr
        self._vadr = vadr
        self._qi = as_index(qadr)
        self._vi = as_index(vadr)
        self._dt = cfg.control_dt
        self.conf = mink.Configuration(model)
        self.frame_task = mink.FrameTask(
            site_name,
            "site",
            position_cost=cfg.position_cost,
            orientation_cost=cfg.orientation_cost,
            lm_damping=cfg.frame_lm_damping,
        )
        self.posture_task = mink.PostureTask(model, cost=cfg.posture_cost)
        self.config_limit = mink.ConfigurationLimit(
            model, gain=cfg.limit_gain, min_distance_from_limits=cfg.limit_margin
        )
        if cfg.max_joint_velocity is not None:
            vmax = per_joint("max_joint_velocity", cfg.max_joint_velocity, n)
        elif velocity_limits is not None:
            vmax = np.asarray(velocity_limits, dtype=float)
            if vmax.shape != (n,) or not np.all(np.isfinite(vmax)) or np.any(vmax <= 0):
                raise ConfigError(f"velocity_limits must be positive with shape ({n},)")
        else:
            vmax = np.full(n, _DEFAULT_VMAX)
        self.velocity_limits = vmax.copy()
        self._velocity_limit = mink.VelocityLimit(
            model, {j: float(v) for j, v in zip(joint_names, vmax, strict=True)}
        )
        self.collision_limit = collision_limit
        self._tasks = [self.frame_task, self.posture_task]
        self._limits: list[mink.Limit] = [self.config_limit, self._velocity_limit]
        if self.collision_limit is not None:
            self._limits.append(self.collision_limit)

        nv = model.nv
        self._vmax_dt = vmax * self._dt
        arm_lower = self.config_limit.lower[self._qadr]
        arm_upper = self.config_limit.upper[self._qadr]
        unlimited = ~model.jnt_limited[self._jnt_ids].astype(bool)
        arm_lower[unlimited] = -np.inf
        arm_upper[unlimited] = np.inf
        self.q_lower = arm_lower
        self.q_upper = arm_upper
        # The mink backend's joint bounds on dq (for its limit-active flag): views into
        # _lo / _hi when the arm dofs are contiguous.
        self._lohi = np.zeros((2, nv))
        self._lo = self._lohi[0]
        self._hi = self._lohi[1]
        self._dq = np.zeros(nv)
        self._damping = 1e-12  # mink.solve_ik's default Levenberg-Marquardt damping
        self._frozen = np.ones(nv, dtype=bool)
        self._frozen[self._vadr] = False
        self._posture_c_scale = cfg.posture_cost**2 * self.posture_task.gain
        self._posture_target_arm = np.asarray(home_q, dtype=float).copy()
        self._bounds_copy = not isinstance(self._vi, slice)
        self._bounds_arm = np.zeros((2, n)) if self._bounds_copy else self._lohi[:, self._vi]
        self._lo_arm = self._bounds_arm[0]
        self._hi_arm = self._bounds_arm[1]
        self._q_limits = np.stack([self.q_lower, self.q_upper])
        self._bounds_floor = np.stack([-self._vmax_dt, np.full(n, -np.inf)])
        self._bounds_ceil = np.stack([np.full(n, np.inf), self._vmax_dt])
        self._near_offset = np.array([[1e-9], [-1e-9]])
        self._bounds_near = np.zeros((2, n))
        # The compiled box backend works on the arm dofs only (the other dofs stay put).
        self._n = n
        self._vi_arr = np.asarray(vadr, dtype=np.int64)
        self._site_id = int(model.site(site_name).id)
        self._cost = np.asarray(self.frame_task.cost, dtype=float).copy()
        self._jac = np.zeros((6, nv))
        self._jacp = self._jac[:3]
        self._jacr = self._jac[3:]
        self._qp_buf = np.zeros((2 * n + 4, n))
        self._Ha = self._qp_buf[:n]
        self._ca = self._qp_buf[n]
        self._lo_a = self._qp_buf[n + 1]
        self._hi_a = self._qp_buf[n + 2]
        self._xa = self._qp_buf[n + 3]
        self._no_rows_a = np.zeros((0, n))
        self._sense_a = np.zeros(n, dtype=c_int)
        self._posture_diag_a = np.full(n, cfg.posture_cost**2 + self._damping)
        # Packed parameters of the compiled QP (envs.robot._ik_kernels.ik_step).
        self._fpar = np.concatenate(
            [
                [
                    self.frame_task.gain,
                    self.frame_task.lm_damping,
                    self._posture_c_scale,
                    self.config_limit.gain,
                ],
                self._cost,
            ]
        )
        self._arm_par = np.stack(
            [
                self._posture_target_arm,
                self._posture_diag_a,
                self._vmax_dt,
                self.q_lower,
                self.q_upper,
            ]
        )
        # Views into the IK configuration's data (valid for its lifetime).
        cdata = self.conf.data
        self._c_qpos = cdata.qpos
        self._c_site_xpos = cdata.site_xpos[self._site_id]
        self._c_site_xmat = cdata.site_xmat[self._site_id]
        self._q_arm = cdata.qpos[self._qi]  # a view when the addresses are contiguous
        self._q_arm_is_view = isinstance(self._qi, slice)
        self._unconstrained = 0  # steps solved in closed form (for benchmarks)
        self._near: bool | None = False
        self._qp = 0  # steps handed to DAQP

    def solve(self) -> tuple[np.ndarray, bool, bool]:
        """Return (dq over one control period, solver failed, limit active).

        ``dq`` has shape (nv,) [rad] (zero on the dofs that are not the arm's) and is a
        buffer the next call overwrites.
        """
        cfg, conf, dt = self.config, self.conf, self._dt
        try:
            if cfg.ik_backend == "mink":
                v = mink.solve_ik(
                    conf,
                    self._tasks,
                    dt,
                    cfg.solver,
                    damping=self._damping,
                    limits=self._limits,
                )
                dq = self._dq
                np.multiply(v, dt, out=dq)
                dq[self._frozen] = 0.0
                self._box_bounds(conf.data.qpos[self._qi])
                arm = dq[self._vi]
                near = self._bounds_near  # (lower + 1e-9, upper - 1e-9)
                if not np.isfinite(dq).all():
                    dq = None
                else:
                    active = bool((arm <= near[0]).any() or (arm >= near[1]).any())
            else:
                dq = self._solve_box()
                if dq is not None:
                    active = self._near
                    if active is None:
                        active = bool(_kernels.near_bounds(self._xa, self._lo_a, self._hi_a))
        except (mink.MinkError, ValueError, np.linalg.LinAlgError):
            dq = None
        if dq is None:
            self._dq[:] = 0.0
            return self._dq, True, False
        return dq, False, active

    def integrate(self, dq: np.ndarray) -> None:
        """Move the IK configuration by ``dq`` (nv,) [rad] and update its kinematics and
        Jacobian quantities (what ``mink.Configuration.integrate_inplace(dq, 1)`` does)."""
        model, data = self.conf.model, self.conf.data
        mujoco.mj_integratePos(model, self._c_qpos, dq, 1.0)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        if model.neq > 0:
            mujoco.mj_makeConstraint(model, data)

    def _box_bounds(self, q: np.ndarray) -> None:
        """Joint position (ConfigurationLimit) and velocity (VelocityLimit) bounds on dq."""
        # Rows (lower, upper) at once: gain (limit - q), clipped to -vmax dt from
        # below (lower row) and to vmax dt from above (upper row).
        bounds = self._bounds_arm
        np.subtract(self._q_limits, q, out=bounds)
        bounds *= self.config_limit.gain
        np.maximum(bounds, self._bounds_floor, out=bounds)
        np.minimum(bounds, self._bounds_ceil, out=bounds)
        lo = self._lo_arm
        np.minimum(lo, self._hi_arm, out=lo)  # never an empty box (q_ref stays inside)
        np.add(bounds, self._near_offset, out=self._bounds_near)
        if self._bounds_copy:
            self._lo[self._vi] = lo
            self._hi[self._vi] = self._hi_arm

    def _solve_box(self) -> np.ndarray | None:
        """The mink QP on the arm dofs: closed form when no inequality binds, else DAQP."""
        conf = self.conf
        model, data = conf.model, conf.data
        mujoco.mj_jacSite(model, data, self._jacp, self._jacr, self._site_id)
        q = self._q_arm if self._q_arm_is_view else self._c_qpos[self._qi]
        H, c, lo, hi, x = self._Ha, self._ca, self._lo_a, self._hi_a, self._xa
        state = _kernels.ik_step(
            self._c_site_xpos,
            self._c_site_xmat,
            self._jac,
            self.frame_task.transform_target_to_world.wxyz_xyz,
            q,
            self._vi_arr,
            self._fpar,
            self._arm_par,
            self._qp_buf,
        )
        self._near = state == 4
        if state == 4:
            state = 0
        rows = None
        limit = self.collision_limit
        if limit is not None:
            survivors = limit._broadphase_survivors(data)
            if survivors.size:
                G, h = limit.active_rows(conf, self._dt, survivors)
                if h.shape[0]:
                    rows = (np.ascontiguousarray(G[:, self._vi]), h)
                    if state == 0 and bool(np.any(rows[0] @ x > h)):
                        state = 1
        if state != 0:
            self._near = None  # computed from the QP's solution
            self._qp += 1
            if rows is None:
                A, upper, lower, sense = self._no_rows_a, hi, lo, self._sense_a
            else:
                A, h = rows
                m = h.shape[0]
                upper = np.concatenate([hi, h])
                lower = np.concatenate([lo, np.full(m, -_NO_BOUND)])
                sense = np.zeros(self._n + m, dtype=c_int)
            sol, _, exitflag, _ = daqp.solve(H, c, A, upper, lower, sense)
            if exitflag <= 0 or not np.isfinite(sol).all():
                return None
            x[:] = sol
        else:
            self._unconstrained += 1
        dq = self._dq
        dq[self._vi] = x
        return dq
