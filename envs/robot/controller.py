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
from ctypes import c_int
from dataclasses import dataclass, fields
from typing import Any, Literal, NamedTuple

import daqp
import mink
import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio
from mink.limits.collision_avoidance_limit import (
    compute_contact_normal_jacobian as _contact_normal_jacobian,
)

from envs.exceptions import ConfigError, InvalidCommandError, UnknownNameError

__all__ = [
    "MODES",
    "WORKSPACES",
    "CartesianVelocityController",
    "ControlStatus",
    "ControllerConfig",
    "WorkspaceBox",
]

MODES = ("position", "torque")
"""The command modes a controller supports."""

_IK_BACKENDS = ("box", "mink")
_NO_BOUND = 1e30  # DAQP's "no bound".
_DEFAULT_VMAX = 2.0  # [rad/s], when neither the config nor the arm gives limits
_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def _as_index(ids: np.ndarray) -> slice | np.ndarray:
    """A slice when ``ids`` are consecutive (indexing then gives views), else ``ids``."""
    if ids.size and np.all(np.diff(ids) == 1):
        return slice(int(ids[0]), int(ids[-1]) + 1)
    return ids


def _norm3(x: np.ndarray) -> float:
    return math.sqrt(float(x @ x))


@dataclass(frozen=True)
class WorkspaceBox:
    """An axis-aligned box of end-effector positions in the world frame.

    Attributes:
        center: Box centre, shape (3,), [m].
        half_size: Half extents along x, y, z, shape (3,), [m].
    """

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]

    @property
    def lower(self) -> np.ndarray:
        """Lower corner, shape (3,), [m]."""
        return np.asarray(self.center) - np.asarray(self.half_size)

    @property
    def upper(self) -> np.ndarray:
        """Upper corner, shape (3,), [m]."""
        return np.asarray(self.center) + np.asarray(self.half_size)

    def contains(self, points: npt.ArrayLike) -> np.ndarray:
        """Which points lie inside: points shape (N, 3) or (3,), [m] -> bool (N,) or ()."""
        p = np.asarray(points, dtype=float)
        return np.all((p >= self.lower) & (p <= self.upper), axis=-1)


WORKSPACES: dict[str, WorkspaceBox] = {
    # Arm base at the world origin on the table top (z = 0), flange held pointing down
    # as at ``home``. Measured (benchmarks/workspace.py, docs/controller.md): inside
    # these boxes the controller tracks straight lines and circles without saturating.
    "kuka": WorkspaceBox(center=(0.58, 0.0, 0.30), half_size=(0.12, 0.20, 0.13)),
    "wam": WorkspaceBox(center=(0.56, 0.0, 0.32), half_size=(0.15, 0.20, 0.15)),
}
"""The documented tracking workspace of each arm (base at the world origin)."""


def _per_joint(name: str, value: float | tuple[float, ...], n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ConfigError(f"{name} must be a float or a tuple of {n} floats; got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of :class:`CartesianVelocityController`, with measured defaults.

    Scalars that are per joint may also be tuples of 7 values (joint1..joint7).
    See ``docs/controller.md`` for the measurements behind the defaults.

    Attributes:
        mode: ``"position"`` (position actuators track the IK solution) or
            ``"torque"`` (motors, joint impedance plus pinocchio inverse dynamics).
        control_dt: Control period in [s]; an integer multiple of the model's
            timestep. 0.002 s = 500 Hz.
        position_cost: FrameTask position cost in [1/m].
        orientation_cost: FrameTask orientation cost in [1/rad].
        posture_cost: PostureTask cost towards ``home`` in [1/rad]. Keep it small
            relative to the frame error of one step (``|v| * control_dt``, 0.3 mm at
            0.15 m/s): 1e-2 and above measurably degrade velocity tracking, see the
            docs.
        frame_lm_damping: FrameTask Levenberg-Marquardt damping (unitless), active
            only when the frame error is large (unreachable targets).
        max_joint_velocity: VelocityLimit in [rad/s]. None: the arm's velocity limits
            (``velocity_limits`` argument of the controller, e.g. ``ArmSpec``), or
            2 rad/s when none are given.
        limit_gain: ConfigurationLimit gain in (0, 1].
        limit_margin: Distance kept from the joint limits in [rad].
        max_lead: How far the reference position may run ahead of the actual end
            effector, in [m]; beyond that it is clamped and the step is saturated.
        max_lead_angle: Same for the orientation, in [rad].
        saturation_position_tolerance: The step reports saturation when the IK
            reference misses the desired position by more than this, in [m].
        saturation_angle_tolerance: Same for the orientation, in [rad].
        collision_min_distance: Distance kept between arm and obstacle geoms [m].
        collision_detection_distance: Distance below which an arm-obstacle pair
            becomes a constraint [m].
        collision_gain: CollisionAvoidanceLimit gain in (0, 1].
        position_bandwidth: Position mode: servo natural frequency omega in
            [rad/s]. Each actuator gets ``kp = I omega**2`` and
            ``kv = 2 zeta omega I``, with ``I`` the joint's diagonal entry of the mass
            matrix at ``home`` (armature included), so light wrist joints get light
            gains. None: use ``position_kp`` / ``position_kv``, or keep the model's
            gains when those are None too.
        position_damping_ratio: Position mode: damping ratio zeta.
        position_kp: Explicit position-actuator stiffness in [N m/rad] (used when
            ``position_bandwidth`` is None).
        position_kv: Explicit position-actuator damping in [N m s/rad].
        velocity_feedforward: Position mode: add ``kv / kp * qd_ref`` to the target
            so the actuator damps the velocity error instead of the velocity.
        bias_compensation: Position mode: add ``b(q, qd) / kp`` (gravity and
            Coriolis from pinocchio when given, else from MuJoCo's ``qfrc_bias``).
        torque_bandwidth: Torque mode: natural frequency omega in [rad/s] of the
            computed-torque joint impedance ``tau = M(q) (qdd_ref + omega**2 e +
            2 zeta omega de) + h(q, qd)`` (e = q_ref - q; pinocchio rnea).
        torque_damping_ratio: Torque mode: damping ratio zeta.
        acceleration_feedforward: Torque mode: feed the reference acceleration
            through the inverse dynamics.
        ik_backend: ``"box"`` passes the mink tasks and limits to DAQP with the
            joint limits as simple bounds (fast); ``"mink"`` calls
            :func:`mink.solve_ik` with the same tasks and limits (reference; the
            two give the same solution).
        solver: QP solver; only ``"daqp"`` is supported by the ``"box"`` backend.
    """

    mode: Literal["position", "torque"] = "position"
    control_dt: float = 0.002
    position_cost: float = 1.0
    orientation_cost: float = 1.0
    posture_cost: float = 1e-3
    frame_lm_damping: float = 1.0
    max_joint_velocity: float | tuple[float, ...] | None = None
    limit_gain: float = 0.95
    limit_margin: float = 0.01
    max_lead: float = 0.02
    max_lead_angle: float = 0.1
    saturation_position_tolerance: float = 1e-3
    saturation_angle_tolerance: float = 1e-2
    collision_min_distance: float = 0.005
    collision_detection_distance: float = 0.03
    collision_gain: float = 0.85
    position_bandwidth: float | None = 120.0
    position_damping_ratio: float = 1.0
    position_kp: float | tuple[float, ...] | None = None
    position_kv: float | tuple[float, ...] | None = None
    velocity_feedforward: bool = True
    bias_compensation: bool = True
    torque_bandwidth: float = 100.0
    torque_damping_ratio: float = 1.0
    acceleration_feedforward: bool = True
    ik_backend: Literal["box", "mink"] = "box"
    solver: str = "daqp"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"unknown mode {self.mode!r}; available: {', '.join(MODES)}")
        if self.ik_backend not in _IK_BACKENDS:
            raise ConfigError(
                f"unknown ik_backend {self.ik_backend!r}; available: {', '.join(_IK_BACKENDS)}"
            )
        if self.ik_backend == "box" and self.solver != "daqp":
            raise ConfigError(f"ik_backend 'box' supports solver 'daqp' only; got {self.solver!r}")
        positive = (
            "control_dt",
            "max_lead",
            "max_lead_angle",
            "saturation_position_tolerance",
            "saturation_angle_tolerance",
            "collision_detection_distance",
        )
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a positive finite number; got {value!r}")
        non_negative = (
            "position_cost",
            "orientation_cost",
            "posture_cost",
            "frame_lm_damping",
            "limit_margin",
            "collision_min_distance",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be a non-negative finite number; got {value!r}")
        for name in ("limit_gain", "collision_gain"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ConfigError(f"{name} must be in (0, 1]; got {value!r}")
        for name in ("position_bandwidth", "torque_bandwidth"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a positive finite number; got {value!r}")
        for name in ("position_damping_ratio", "torque_damping_ratio"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be a non-negative finite number; got {value!r}")
        per_joint = [] if self.max_joint_velocity is None else ["max_joint_velocity"]
        per_joint += [n for n in ("position_kp", "position_kv") if getattr(self, n) is not None]
        for name in per_joint:
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim > 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ConfigError(f"{name} must be non-negative and finite; got {arr!r}")
        if self.max_joint_velocity is not None and np.any(np.asarray(self.max_joint_velocity) <= 0):
            raise ConfigError("max_joint_velocity must be positive")
        if self.position_kp is not None and np.any(np.asarray(self.position_kp) <= 0):
            raise ConfigError("position_kp must be positive")
        if (self.position_kp is None) != (self.position_kv is None):
            raise ConfigError("set both position_kp and position_kv, or neither")

    def replace(self, **changes: Any) -> ControllerConfig:
        """Return a copy with some fields changed (validated like the original)."""
        names = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            available = ", ".join(sorted(names))
            raise ConfigError(
                f"unknown ControllerConfig field(s) {unknown}; available: {available}"
            )
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return ControllerConfig(**values)


class ControlStatus(NamedTuple):
    """What one control step did (all arrays are copies, world frame).

    Attributes:
        time: Simulation time after the step in [s].
        commanded_velocity: Commanded end-effector linear velocity, shape (3,), [m/s].
        achieved_velocity: Mean end-effector linear velocity over the step, shape
            (3,), [m/s] (finite difference of the site position).
        commanded_angular_velocity: Commanded angular velocity, shape (3,), [rad/s].
        achieved_angular_velocity: Mean angular velocity over the step, shape (3,),
            [rad/s].
        velocity_error: ``|achieved_velocity - commanded_velocity|`` in [m/s].
        position_error: Distance between the desired (integrated) position
            reference and the actual end effector after the step, in [m].
        orientation_error: Angle between the desired orientation and the actual
            one after the step, in [rad].
        saturated: True when the command could not be followed this step (the
            reference was clamped, the IK missed the target by more than the
            tolerance, or the solver failed).
        lead_clamped: The reference was clamped to ``max_lead`` of the actual pose.
        ik_residual: Distance between the desired position and the IK reference
            configuration's end effector after the IK step, in [m].
        limit_active: A joint position or velocity bound was active in the IK.
        solver_failed: The QP failed; the IK reference was held (zero velocity).
        ik_time: Wall time of building and solving the IK in [s].
    """

    time: float
    commanded_velocity: np.ndarray
    achieved_velocity: np.ndarray
    commanded_angular_velocity: np.ndarray
    achieved_angular_velocity: np.ndarray
    velocity_error: float
    position_error: float
    orientation_error: float
    saturated: bool
    lead_clamped: bool
    ik_residual: float
    limit_active: bool
    solver_failed: bool
    ik_time: float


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


def _mat_to_quat(xmat: np.ndarray, out: np.ndarray) -> np.ndarray:
    mujoco.mju_mat2Quat(out, xmat)
    return out


class _ObstacleAvoidanceLimit(mink.CollisionAvoidanceLimit):
    """mink's collision avoidance between arm geoms and obstacle geoms, with a tighter
    broadphase.

    mink's own broadphase compares bounding spheres, which for a table top (a 1.2 m box)
    keeps every pair. Here each pair is culled when the arm geom's bounding sphere is
    farther than the detection distance from the obstacle's bounding box (in the
    obstacle's frame): a valid lower bound of the true distance, so the constraint is
    the same as mink's unfiltered one. The constraint rows, bounds and normal Jacobians
    are mink's (:meth:`mink.CollisionAvoidanceLimit.compute_qp_inequalities`).

    When nothing survives, the smallest margin is kept and later calls on the same data
    return no survivor without the broadphase while no arm geom or obstacle has moved by
    half that margin since (and no obstacle has rotated): a conservative bound, so the
    result is the one the full broadphase would give.
    """

    def __init__(
        self, model: mujoco.MjModel, arm: Sequence[int], obstacles: Sequence[int], **kwargs: Any
    ) -> None:
        super().__init__(model, geom_pairs=[(list(arm), list(obstacles))], **kwargs)
        # mink builds the pairs through a set; sort them so the constraint rows, and
        # hence the solution, never depend on hashing order.
        self.geom_id_pairs = sorted(self.geom_id_pairs)
        self.max_num_contacts = len(self.geom_id_pairs)
        self.broadphase = True
        self.broadphase_min_pairs = 0
        obstacle_set = set(int(g) for g in obstacles)
        pairs = np.array(self.geom_id_pairs, dtype=int).reshape(-1, 2)
        first_is_obstacle = np.array([int(a) in obstacle_set for a, _ in pairs], dtype=bool)
        self._obs = np.where(first_is_obstacle, pairs[:, 0], pairs[:, 1])
        self._arm = np.where(first_is_obstacle, pairs[:, 1], pairs[:, 0])
        unbounded = np.isin(
            model.geom_type[self._obs],
            [int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_HFIELD)],
        )
        self._always = np.nonzero(unbounded)[0]
        self._tested = np.nonzero(~unbounded)[0]
        # Grid of (obstacle, arm geom) for the bounded obstacles: one batched
        # transform per step instead of one per pair.
        tested = np.nonzero(~unbounded)[0]
        self._arm_u = np.unique(self._arm[tested])
        self._obs_u = np.unique(self._obs[tested])
        grid = np.full((self._obs_u.size, self._arm_u.size), -1, dtype=int)
        for idx in tested:
            o = np.searchsorted(self._obs_u, self._obs[idx])
            g = np.searchsorted(self._arm_u, self._arm[idx])
            grid[o, g] = idx
        self._grid = grid
        self._grid_valid = grid >= 0
        self._aabb_center = model.geom_aabb[self._obs_u, None, :3].copy()
        self._aabb_half = model.geom_aabb[self._obs_u, None, 3:].copy()
        self._reach = (model.geom_rbound[self._arm_u] + self.collision_detection_distance) ** 2

        # Skipping the broadphase: the (obstacle, arm geom) margins of the last full
        # broadphase and the geom positions it saw (see _broadphase_survivors).
        self._reach_dist = model.geom_rbound[self._arm_u] + self.collision_detection_distance
        self._invalid_inf = np.where(self._grid_valid, 0.0, np.inf)
        self._watched = np.concatenate([self._arm_u, self._obs_u])
        self._seen_data: mujoco.MjData | None = None
        self._seen_xpos = np.empty((self._watched.size, 3))
        self._seen_xmat = np.empty((self._obs_u.size, 9))
        self._obs_index = _as_index(self._obs_u)
        self._slack = -np.inf
        self._empty = np.zeros(0, dtype=int)

    def _broadphase_survivors(self, data: mujoco.MjData) -> np.ndarray:
        if self._arm_u.size == 0:
            return self._always
        xpos = data.geom_xpos
        if self._always.size == 0 and data is self._seen_data:
            # Certainly no survivor: after the last full broadphase every arm sphere
            # was at least ``slack`` beyond the detection distance of every obstacle
            # box, and since then no arm geom nor obstacle moved by more than
            # ``moved`` (obstacles not rotated). The sphere-box distance is
            # 1-Lipschitz in either position, so every pair is still farther than
            # slack - 2 * moved > 0 (1e-9 m kept for rounding).
            diff = xpos[self._watched]
            diff -= self._seen_xpos
            flat = diff.ravel()
            moved = float(flat @ flat)  # >= the largest squared displacement
            if (
                2.0 * math.sqrt(moved) < self._slack - 1e-9
                and (data.geom_xmat[self._obs_index] == self._seen_xmat).all()
            ):
                return self._empty
        rot = data.geom_xmat[self._obs_u].reshape(-1, 3, 3)
        offset = xpos[self._arm_u][None, :, :] - xpos[self._obs_u][:, None, :]
        local = np.matmul(offset, rot)  # (obstacle, arm, 3): R^T (c_arm - c_obs)
        local -= self._aabb_center
        np.abs(local, out=local)
        local -= self._aabb_half
        np.maximum(local, 0.0, out=local)
        local *= local
        dist_sq = local.sum(axis=2)
        near = dist_sq <= self._reach
        near &= self._grid_valid
        found = self._grid[near]
        # Remember the margins for the next call (only worth it when none survived).
        if found.size == 0 and self._always.size == 0:
            margin = np.sqrt(dist_sq)
            margin -= self._reach_dist
            margin += self._invalid_inf
            self._slack = float(margin.min())
            self._seen_xpos[:] = xpos[self._watched]
            self._seen_xmat[:] = data.geom_xmat[self._obs_u]
            self._seen_data = data
        else:
            self._seen_data = None
        if self._always.size:
            return np.concatenate([self._always, found])
        return found

    def active_rows(
        self, configuration: mink.Configuration, dt: float, survivors: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The finite rows of :meth:`compute_qp_inequalities` (same order and values),
        given this configuration's broadphase survivors: (G, h) with m rows."""
        model = self.model
        data = configuration.data
        fromto, normal, jac1, jac2 = self._fromto, self._normal, self._jac1, self._jac2
        distmax = self.collision_detection_distance
        min_dist = self.minimum_distance_from_collisions
        gain = self.gain
        relaxation = self.bound_relaxation
        rows = []
        bounds = []
        for idx in np.sort(survivors):
            geom1_id, geom2_id = self.geom_id_pairs[idx]
            dist = mujoco.mj_geomDistance(model, data, geom1_id, geom2_id, distmax, fromto)
            if abs(dist - distmax) < 1e-12:
                continue
            row = _contact_normal_jacobian(
                model, data, geom1_id, geom2_id, fromto, normal, jac1, jac2
            )
            if dist > min_dist:
                bound = (gain * (dist - min_dist) / dt) + relaxation
            else:
                bound = relaxation
            if not math.isfinite(bound):
                continue
            sign = -1.0 if dist >= 0 else 1.0
            rows.append(sign * row)
            bounds.append(bound)
        if not rows:
            return np.zeros((0, model.nv)), np.zeros(0)
        return np.array(rows), np.array(bounds)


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
        self._qi = _as_index(self._qadr)
        self._vi = _as_index(self._vadr)
        self._ai = _as_index(self._act_ids)

        nsub = cfg.control_dt / model.opt.timestep
        self._n_substeps = round(nsub)
        if self._n_substeps < 1 or abs(nsub - self._n_substeps) > 1e-6:
            raise ConfigError(
                f"control_dt {cfg.control_dt} s must be an integer multiple of the model "
                f"timestep {model.opt.timestep} s"
            )
        self._dt = cfg.control_dt
        self._sim_dt = model.opt.timestep

        self.home_q = self._resolve_home(home_q)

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

        self._configure_actuators(torque_limits)

        # ---- mink IK problem (created once; reused every step) ----
        self._conf = mink.Configuration(model)
        self._frame_task = mink.FrameTask(
            site_name,
            "site",
            position_cost=cfg.position_cost,
            orientation_cost=cfg.orientation_cost,
            lm_damping=cfg.frame_lm_damping,
        )
        self._posture_task = mink.PostureTask(model, cost=cfg.posture_cost)
        self._config_limit = mink.ConfigurationLimit(
            model, gain=cfg.limit_gain, min_distance_from_limits=cfg.limit_margin
        )
        if cfg.max_joint_velocity is not None:
            vmax = _per_joint("max_joint_velocity", cfg.max_joint_velocity, n)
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
        self._collision_limit = self._make_collision_limit(obstacle_geoms, arm_geoms)
        self._tasks = [self._frame_task, self._posture_task]
        self._limits: list[mink.Limit] = [self._config_limit, self._velocity_limit]
        if self._collision_limit is not None:
            self._limits.append(self._collision_limit)

        nv = model.nv
        self._nv = nv
        self._vmax_dt = vmax * self._dt
        arm_lower = self._config_limit.lower[self._qadr]
        arm_upper = self._config_limit.upper[self._qadr]
        unlimited = ~model.jnt_limited[self._jnt_ids].astype(bool)
        arm_lower[unlimited] = -np.inf
        arm_upper[unlimited] = np.inf
        self._q_lower = arm_lower
        self._q_upper = arm_upper
        # Scratch buffers for the box backend.
        self._H = np.empty((nv, nv))
        self._c = np.empty(nv)
        self._lohi = np.zeros((2, nv))
        self._lo = self._lohi[0]
        self._hi = self._lohi[1]
        self._no_rows = np.zeros((0, nv))
        self._sense = np.zeros(nv, dtype=c_int)
        self._dq = np.zeros(nv)
        self._damping = 1e-12  # mink.solve_ik's default Levenberg-Marquardt damping
        self._posture_diag = np.zeros(nv)
        self._frozen = np.ones(nv, dtype=bool)
        self._frozen[self._vadr] = False
        self._any_frozen = bool(self._frozen.any())
        self._posture_diag[:] = 1.0  # frozen dofs: any positive curvature (dq = 0 there)
        self._posture_diag[self._vadr] = cfg.posture_cost**2
        self._posture_c_scale = cfg.posture_cost**2 * self._posture_task.gain
        self._eye = np.eye(nv)
        self._mu_eye = np.empty((nv, nv))
        self._posture_hessian = np.diag(self._posture_diag + self._damping)
        self._posture_target_arm = self.home_q.copy()
        # Joint bounds on dq: views into _lo / _hi when the arm dofs are contiguous.
        self._bounds_copy = not isinstance(self._vi, slice)
        self._bounds_arm = np.zeros((2, n)) if self._bounds_copy else self._lohi[:, self._vi]
        self._lo_arm = self._bounds_arm[0]
        self._hi_arm = self._bounds_arm[1]
        self._q_limits = np.stack([self._q_lower, self._q_upper])
        self._bounds_floor = np.stack([-self._vmax_dt, np.full(n, -np.inf)])
        self._bounds_ceil = np.stack([np.full(n, np.inf), self._vmax_dt])
        self._near_offset = np.array([[1e-9], [-1e-9]])
        self._bounds_near = np.zeros((2, n))
        self._cos_half_lead = math.cos(0.5 * cfg.max_lead_angle)

        # Gains.
        self._torque_kp = cfg.torque_bandwidth**2
        self._torque_kd = 2.0 * cfg.torque_damping_ratio * cfg.torque_bandwidth
        self._dof_damping = model.dof_damping[self._vadr].copy()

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
        self._perr = np.empty(n)
        self._tmp_joint = np.empty(n)
        self._tmp_joint2 = np.empty(n)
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
        """Build the controller for a scene composed by :func:`envs.scene.build_scene`.

        Takes the prefixed names, the arm's home pose, velocity limits and pinocchio
        model (placed at the scene's base pose) from the arm's spec.

        Args:
            model: The compiled scene.
            data: Its data.
            names: The scene's :class:`envs.scene.SceneNames`.
            config: Controller settings.
            avoid: Geoms to keep away from. Default: the table and the obstacles (not
                the polishing surface, which the tool must touch).

        Returns:
            The controller (call :meth:`reset` before stepping).
        """
        from envs.arms import arm_spec, pinocchio_model  # (lazy: arms imports pinocchio models)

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

    def _home_inertia(self) -> np.ndarray:
        """Diagonal of the joint-space mass matrix at home (armature included)."""
        scratch = mujoco.MjData(self.model)
        scratch.qpos[self._qadr] = self.home_q
        mujoco.mj_forward(self.model, scratch)
        mass = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, scratch, mass)
        return np.diag(mass)[self._vadr].copy()

    def _configure_actuators(self, torque_limits: npt.ArrayLike | None) -> None:
        model, cfg, ids = self.model, self.config, self._act_ids
        self._gear = model.actuator_gear[ids, 0].copy()
        if cfg.mode == "position":
            kp = kv = None
            if cfg.position_bandwidth is not None:
                inertia = self._home_inertia()
                kp = inertia * cfg.position_bandwidth**2
                kv = inertia * (2.0 * cfg.position_damping_ratio * cfg.position_bandwidth)
            elif cfg.position_kp is not None:
                kp = _per_joint("position_kp", cfg.position_kp, self.n_joints)
                kv = _per_joint("position_kv", cfg.position_kv, self.n_joints)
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

    def _make_collision_limit(
        self, obstacle_geoms: Sequence[str], arm_geoms: Sequence[str] | None
    ) -> mink.CollisionAvoidanceLimit | None:
        if not obstacle_geoms:
            return None
        model = self.model
        obstacles = [self._name2id(mujoco.mjtObj.mjOBJ_GEOM, g, "geom") for g in obstacle_geoms]
        if arm_geoms is None:
            moved = set()
            for jid in self._jnt_ids:
                moved.add(int(model.jnt_bodyid[jid]))
            # Every descendant of a body moved by an arm joint moves with the arm.
            for b in range(model.nbody):
                p = b
                while p > 0:
                    if p in moved:
                        moved.add(b)
                        break
                    p = int(model.body_parentid[p])
            arm = [
                g
                for g in range(model.ngeom)
                if int(model.geom_bodyid[g]) in moved
                and (model.geom_contype[g] or model.geom_conaffinity[g])
            ]
        else:
            arm = [self._name2id(mujoco.mjtObj.mjOBJ_GEOM, g, "geom") for g in arm_geoms]
        if not arm:
            raise ConfigError("collision avoidance needs arm geoms; none collide in this model")
        cfg = self.config
        limit = _ObstacleAvoidanceLimit(
            model,
            arm,
            obstacles,
            gain=cfg.collision_gain,
            minimum_distance_from_collisions=cfg.collision_min_distance,
            collision_detection_distance=cfg.collision_detection_distance,
        )
        return limit

    # ------------------------------------------------------------------ API

    @property
    def q_ref(self) -> np.ndarray:
        """The IK reference configuration of the arm joints, shape (7,), [rad] (copy)."""
        return self._conf.data.qpos[self._qadr].copy()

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
        return self._q_lower.copy()

    @property
    def joint_upper(self) -> np.ndarray:
        """Joint upper bounds the IK keeps (range minus margin), shape (7,), [rad]."""
        return self._q_upper.copy()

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
        conf_q[self._qadr] = np.clip(data.qpos[self._qadr], self._q_lower, self._q_upper)
        self._conf.update(conf_q)
        posture = data.qpos.copy()
        posture[self._qadr] = self.home_q
        self._posture_task.set_target(posture)
        self._read_actual()
        self._p_ref[:] = self._p_act
        self._p_cmd[:] = self._p_act
        self._quat_ref[:] = self._quat_act
        self._frame_task.set_target(
            mink.SE3(wxyz_xyz=np.concatenate([self._quat_ref, self._p_ref]))
        )
        self._target = self._frame_task.transform_target_to_world.wxyz_xyz
        self._qd_ref[:] = 0.0
        self._qdd_ref[:] = 0.0
        self._q_ref_prev[:] = conf_q[self._qadr]
        if self.config.mode == "position":
            self.data.ctrl[self._act_ids] = np.clip(
                conf_q[self._qadr], self._ctrl_lo, self._ctrl_hi
            )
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
        dq, solver_failed, limit_active = self._solve_ik()
        ik_time = time.perf_counter() - t0
        conf = self._conf
        q_prev = self._q_ref_prev
        q_prev[:] = conf.data.qpos[self._qi]
        conf.integrate_inplace(dq, 1.0)
        qd_ref = np.divide(dq[self._vi], dt, out=self._tmp_joint)
        np.subtract(qd_ref, self._qd_ref, out=self._qdd_ref)
        self._qdd_ref /= dt
        self._qd_ref[:] = qd_ref
        vec = self._tmp_vec2
        ik_residual = _norm3(np.subtract(conf.data.site_xpos[sid], self._p_ref, out=vec))
        ik_angle = self._angle_to_ref(conf.data.site_xmat[sid])

        # 3. Joint command and physics.
        p_before, quat_before = self._p_prev, self._quat_prev
        p_before[:] = self._p_act
        quat_before[:] = self._quat_act
        self._actuate_and_step(q_prev)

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
        velocity_error = _norm3(np.subtract(achieved_v, v, out=vec))
        position_error = _norm3(np.subtract(self._p_ref, self._p_act, out=vec))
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
        return _norm3(out)

    def _clamp_lead(self) -> bool:
        cfg = self.config
        clamped = False
        d = np.subtract(self._p_ref, self._p_act, out=self._tmp_vec3)
        dist = _norm3(d)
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

    def _solve_ik(self) -> tuple[np.ndarray, bool, bool]:
        """Return (dq over one control period, solver failed, limit active)."""
        cfg, conf, dt = self.config, self._conf, self._dt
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
            else:
                dq = self._solve_box()
        except (mink.MinkError, ValueError, np.linalg.LinAlgError):
            dq = None
        if dq is None or not np.isfinite(dq).all():
            self._dq[:] = 0.0
            return self._dq, True, False
        arm = dq[self._vi]
        near = self._bounds_near  # (lower + 1e-9, upper - 1e-9), from _box_bounds
        limit_active = bool((arm <= near[0]).any() or (arm >= near[1]).any())
        return dq, False, limit_active

    def _box_bounds(self, q: np.ndarray) -> None:
        """Joint position (ConfigurationLimit) and velocity (VelocityLimit) bounds on dq."""
        # Rows (lower, upper) at once: gain (limit - q), clipped to -vmax dt from
        # below (lower row) and to vmax dt from above (upper row).
        bounds = self._bounds_arm
        np.subtract(self._q_limits, q, out=bounds)
        bounds *= self._config_limit.gain
        np.maximum(bounds, self._bounds_floor, out=bounds)
        np.minimum(bounds, self._bounds_ceil, out=bounds)
        lo = self._lo_arm
        np.minimum(lo, self._hi_arm, out=lo)  # never an empty box (q_ref stays inside)
        np.add(bounds, self._near_offset, out=self._bounds_near)
        if self._bounds_copy:
            self._lo[self._vi] = lo
            self._hi[self._vi] = self._hi_arm

    def _solve_box(self) -> np.ndarray | None:
        """The mink QP, solved by DAQP with the joint limits as simple bounds."""
        conf = self._conf
        nv = self._nv
        # FrameTask: mink computes its weighted error and Jacobian.
        W, e, mu = self._frame_task.compute_qp_residual(conf)
        H = W.T @ W
        c = e @ W
        np.negative(c, out=c)
        # PostureTask: Jacobian identity, error q - q_home (hinge and slide joints), so
        # H += cost^2 I and c += cost^2 * gain * (q - q_home) on the arm dofs.
        q = conf.data.qpos[self._qi]
        perr = np.subtract(q, self._posture_target_arm, out=self._perr)
        perr *= self._posture_c_scale
        c[self._vi] += perr
        H += self._posture_hessian
        if mu:
            H += np.multiply(self._eye, mu, out=self._mu_eye)
        self._box_bounds(q)
        rows, upper, lower, sense = self._no_rows, self._hi, self._lo, self._sense
        limit = self._collision_limit
        if limit is not None:
            survivors = limit._broadphase_survivors(conf.data)
            if survivors.size:
                G, h = limit.active_rows(conf, self._dt, survivors)
                m = h.shape[0]
                if m:
                    rows = G
                    upper = np.concatenate([self._hi, h])
                    lower = np.concatenate([self._lo, np.full(m, -_NO_BOUND)])
                    sense = np.zeros(nv + m, dtype=c_int)
        x, _, exitflag, _ = daqp.solve(H, c, rows, upper, lower, sense)
        if exitflag <= 0:
            return None
        dq = self._dq
        dq[:] = x
        if self._any_frozen:
            dq[self._frozen] = 0.0
        return dq

    def _bias(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None) -> np.ndarray:
        """Inverse dynamics of the arm (pinocchio), or MuJoCo's last qfrc_bias."""
        if self._pin is not None:
            if qdd is None:
                return pinocchio.nonLinearEffects(self._pin, self._pin_data, q, qd)
            return pinocchio.rnea(self._pin, self._pin_data, q, qd, qdd)
        return self.data.qfrc_bias[self._vi]

    def _actuate_and_step(self, q_prev: np.ndarray) -> None:
        model, data, cfg = self.model, self.data, self.config
        qd_ref = self._qd_ref
        qadr, vadr, act = self._qi, self._vi, self._ai
        sim_dt = self._sim_dt
        position = cfg.mode == "position"
        for i in range(self._n_substeps):
            # The reference at the start of this physics step (the state's time).
            q_ref = q_prev + qd_ref * (i * sim_dt) if i else q_prev
            q = data.qpos[qadr]
            qd = data.qvel[vadr]
            tmp = self._tmp_joint
            if position:
                # ctrl = q_ref + (kv qd_ref + b) / kp  =>  actuator force
                # kp (q_ref - q) + kv (qd_ref - qd) + b.
                target = self._tmp_joint2
                target[:] = q_ref
                if cfg.velocity_feedforward:
                    np.multiply(self._kv_over_kp, qd_ref, out=tmp)
                    target += tmp
                if cfg.bias_compensation:
                    np.divide(self._bias(q, qd, None), self._kp, out=tmp)
                    target += tmp
                np.maximum(target, self._ctrl_lo, out=target)
                np.minimum(target, self._ctrl_hi, out=target)
                data.ctrl[act] = target
            else:
                # Computed-torque impedance: tau = M(q) a + h(q, qd) + damping qd with
                # a = qdd_ref + kp (q_ref - q) + kd (qd_ref - qd): one rnea call.
                a = self._tmp_joint2
                np.subtract(q_ref, q, out=a)
                a *= self._torque_kp
                np.subtract(qd_ref, qd, out=tmp)
                tmp *= self._torque_kd
                a += tmp
                if cfg.acceleration_feedforward:
                    a += self._qdd_ref
                tau = self._bias(q, qd, a)
                np.multiply(self._dof_damping, qd, out=tmp)
                tau += tmp
                tau /= self._gear
                np.maximum(tau, self._ctrl_lo, out=tau)
                np.minimum(tau, self._ctrl_hi, out=tau)
                data.ctrl[act] = tau
            mujoco.mj_step(model, data)
