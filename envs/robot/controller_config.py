"""Settings of the Cartesian-velocity controller and the status one control step reports."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Literal, NamedTuple

import numpy as np

from envs.exceptions import ConfigError

__all__ = ["IK_BACKENDS", "MODES", "ControlStatus", "ControllerConfig", "per_joint"]

MODES = ("position", "torque")
"""The command modes a controller supports."""

IK_BACKENDS = ("box", "mink")
"""The IK backends: DAQP on the mink problem with box bounds, or ``mink.solve_ik``."""


def per_joint(name: str, value: float | tuple[float, ...], n: int) -> np.ndarray:
    """``value`` as one float per joint, shape (n,) (a scalar is repeated)."""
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
        if self.ik_backend not in IK_BACKENDS:
            raise ConfigError(
                f"unknown ik_backend {self.ik_backend!r}; available: {', '.join(IK_BACKENDS)}"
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
