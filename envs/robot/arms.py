"""The two 7-DoF arms of the suite: their specs and their pinocchio models.

The MJCF files live in ``assets/<arm>/`` (``<arm>.xml`` the arm alone, ``scene.xml`` the arm on
a table); their numbers and sources are in each folder's README and in ``docs/arms.md``.

pinocchio reads the same MJCF (``pinocchio.buildModelFromMJCF``) but ignores the pose of the
file's root body (the base body ``link0``): every placement comes out relative to that body.
:func:`pinocchio_model` puts the base back where MuJoCo has it, so pinocchio's world frame is
MuJoCo's world frame.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pinocchio

from envs.exceptions import ConfigError, UnknownNameError
from envs.robot.assets import assets_dir

__all__ = [
    "ARMS",
    "ASSETS_DIR",
    "ArmSpec",
    "Pose",
    "arm_spec",
    "file_base_pose",
    "pinocchio_model",
    "pinocchio_model_from_mjcf",
]

ASSETS_DIR = assets_dir()
"""Folder holding one sub-folder of MJCF files per arm."""

ARMS = ("wam", "kuka")
"""Names of the arms, valid arguments of :func:`arm_spec` and :func:`pinocchio_model`."""


def _readonly(values: object, shape: tuple[int, ...], what: str) -> np.ndarray:
    array = np.array(values, dtype=float)
    if array.shape != shape:
        raise ConfigError(f"{what} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{what} must be finite, got {array.tolist()}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Pose:
    """A rigid placement in the world frame.

    Attributes:
        pos: position, shape (3,), in [m].
        quat: orientation as a unit quaternion (w, x, y, z), shape (4,); normalised on
            construction.
    """

    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        pos = _readonly(self.pos, (3,), "Pose.pos")
        quat = np.array(_readonly(self.quat, (4,), "Pose.quat"))
        norm = float(np.linalg.norm(quat))
        if norm < 1e-9:
            raise ConfigError("Pose.quat must be a non-zero quaternion (w, x, y, z)")
        object.__setattr__(self, "pos", pos)
        object.__setattr__(self, "quat", _readonly(quat / norm, (4,), "Pose.quat"))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Pose):
            return NotImplemented
        return bool(np.array_equal(self.pos, other.pos) and np.array_equal(self.quat, other.quat))

    def __hash__(self) -> int:
        return hash((tuple(self.pos), tuple(self.quat)))

    def to_se3(self) -> pinocchio.SE3:
        """Return the pose as a pinocchio ``SE3``."""
        w, x, y, z = self.quat
        return pinocchio.SE3(pinocchio.Quaternion(w, x, y, z).toRotationMatrix(), self.pos.copy())

    @classmethod
    def from_se3(cls, placement: pinocchio.SE3) -> Pose:
        """Build a pose from a pinocchio ``SE3``."""
        q = pinocchio.Quaternion(placement.rotation)
        return cls(pos=np.array(placement.translation), quat=np.array([q.w, q.x, q.y, q.z]))


@dataclass(frozen=True, eq=False)
class ArmSpec:
    """Names, paths and published limits of one arm.

    Attributes:
        name: arm name, one of :data:`ARMS`.
        xml_path: the arm's MJCF file (the arm alone).
        scene_path: the arm's scene MJCF (arm, table, floor, light).
        joint_names: the 7 hinge joints, base to flange.
        actuator_names: the 7 position actuators, in joint order.
        site_name: end-effector site at the flange (also a frame of the pinocchio model).
        base_body: the arm's fixed base body (root body of ``xml_path``).
        keyframe: name of the home keyframe in ``xml_path``.
        home_q: joint positions of the home keyframe, shape (7,), in [rad].
        joint_limits: (lower, upper) joint limits, shape (7, 2), in [rad].
        velocity_limits: joint speed limits, shape (7,), in [rad/s].
    """

    name: str
    xml_path: Path
    scene_path: Path
    joint_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    site_name: str
    base_body: str
    keyframe: str
    home_q: np.ndarray
    joint_limits: np.ndarray
    velocity_limits: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        if len(self.actuator_names) != n:
            raise ConfigError(f"{n} joints but {len(self.actuator_names)} actuators")
        object.__setattr__(self, "home_q", _readonly(self.home_q, (n,), "home_q"))
        object.__setattr__(
            self, "joint_limits", _readonly(self.joint_limits, (n, 2), "joint_limits")
        )
        object.__setattr__(
            self, "velocity_limits", _readonly(self.velocity_limits, (n,), "velocity_limits")
        )

    @property
    def nq(self) -> int:
        """Number of joints (7)."""
        return len(self.joint_names)


_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
_ACTUATORS = tuple(f"actuator{i}" for i in range(1, 8))
_DEG = np.pi / 180.0

# Published numbers (docs/arms.md; the README of each assets/ folder says where they come from).
_SPECS = {
    "wam": dict(
        home_q=(0.0, 0.9, 0.0, 2.0, 0.0, 0.4, 0.0),
        joint_limits=(
            (-2.6, 2.6),
            (-2.0, 2.0),
            (-2.8, 2.8),
            (-0.9, 3.1),
            (-4.76, 1.24),
            (-1.6, 1.6),
            (-3.0, 3.0),
        ),
        # Not in the WAM's source (docs/arms.md#wam-like): a conservative 2 rad/s on every joint.
        velocity_limits=(2.0,) * 7,
    ),
    "kuka": dict(
        home_q=(0.0, 0.7, 0.0, 1.55, 0.0, 0.8916, 0.0),
        # LBR iiwa 14 R820: ±170, ±120, ±170, ±120, ±170, ±120, ±175 deg, written in the MJCF
        # with 5 decimals (2.96706, 2.0944, 3.05433 rad).
        joint_limits=tuple(
            (-round(d * _DEG, 5), round(d * _DEG, 5)) for d in (170, 120, 170, 120, 170, 120, 175)
        ),
        velocity_limits=tuple(d * _DEG for d in (85, 85, 100, 75, 130, 135, 135)),
    ),
}


def arm_spec(name: str) -> ArmSpec:
    """Return the spec of an arm.

    Args:
        name: one of :data:`ARMS` (``"wam"``, ``"kuka"``).

    Returns:
        The arm's :class:`ArmSpec`.

    Raises:
        UnknownNameError: if ``name`` is not one of :data:`ARMS`.
    """
    if name not in ARMS:
        raise UnknownNameError(f"unknown arm {name!r}; available: {', '.join(ARMS)}")
    folder = ASSETS_DIR / name
    return ArmSpec(
        name=name,
        xml_path=folder / f"{name}.xml",
        scene_path=folder / "scene.xml",
        joint_names=_JOINTS,
        actuator_names=_ACTUATORS,
        site_name="attachment_site",
        base_body="link0",
        keyframe="home",
        **_SPECS[name],
    )


def _as_se3(base_pose: Pose | pinocchio.SE3) -> pinocchio.SE3:
    if isinstance(base_pose, Pose):
        return base_pose.to_se3()
    if isinstance(base_pose, pinocchio.SE3):
        return pinocchio.SE3(base_pose)
    raise ConfigError(
        "base_pose must be an envs.robot.arms.Pose, a pinocchio.SE3 or None, "
        f"got {type(base_pose)!r}"
    )


@functools.lru_cache(maxsize=8)
def _root_pose_and_gravity(path: str, root_body: str) -> tuple[Pose, np.ndarray]:
    """Pose of ``root_body`` in the file's world frame and the file's gravity, read by MuJoCo."""
    model = mujoco.MjModel.from_xml_path(path)
    body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, root_body)
    if body_id < 0:
        raise UnknownNameError(f"no body {root_body!r} in {path}")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    pose = Pose(pos=data.xpos[body_id].copy(), quat=data.xquat[body_id].copy())
    return pose, model.opt.gravity.copy()


def file_base_pose(name: str) -> Pose:
    """Return the pose the arm's own MJCF file gives its base body ``link0``.

    A scene that attaches the arm at a frame places ``link0`` at ``frame * file_base_pose``.

    Args:
        name: one of :data:`ARMS`.

    Returns:
        The pose of ``link0`` in the arm file's world frame (the identity for both arms).

    Raises:
        UnknownNameError: if ``name`` is not one of :data:`ARMS`.
    """
    spec = arm_spec(name)
    return _root_pose_and_gravity(str(spec.xml_path.resolve()), spec.base_body)[0]


def pinocchio_model_from_mjcf(
    path: str | Path,
    *,
    base_pose: Pose | pinocchio.SE3 | None = None,
    root_body: str = "link0",
    velocity_limits: np.ndarray | None = None,
) -> pinocchio.Model:
    """Load a fixed-base MJCF arm with pinocchio and place its base in the world frame.

    pinocchio's MJCF parser ignores the pose of the file's root body; this function measures
    where pinocchio put ``root_body`` and moves every joint and frame attached to the universe
    so that ``root_body`` ends up at ``base_pose`` (or, by default, where MuJoCo puts it when
    compiling the same file). It also copies MuJoCo's gravity (``option/gravity``).

    Args:
        path: MJCF file of the arm alone (no ``<include>``).
        base_pose: world pose of ``root_body``; ``None`` keeps the pose the file gives it.
        root_body: name of the fixed base body (the root of the kinematic tree).
        velocity_limits: joint speed limits, shape (nv,), in [rad/s], stored in
            ``model.velocityLimit``; ``None`` leaves pinocchio's defaults.

    Returns:
        The pinocchio model, world frame = MuJoCo's world frame. Its frames include
        ``root_body``, every body and joint, and one ``OP_FRAME`` per MJCF site.

    Raises:
        UnknownNameError: if ``root_body`` is not a body of the file.
        ConfigError: if ``base_pose`` or ``velocity_limits`` is malformed.
    """
    path = str(Path(path).resolve())
    file_root_pose, gravity = _root_pose_and_gravity(path, root_body)
    target = file_root_pose.to_se3() if base_pose is None else _as_se3(base_pose)
    model = pinocchio.buildModelFromMJCF(path)
    if not model.existFrame(root_body):
        raise UnknownNameError(f"pinocchio found no frame {root_body!r} in {path}")
    # Where pinocchio placed the root body (identity with pin 3.x/4.x, which drops its pose).
    placed = model.frames[model.getFrameId(root_body)].placement
    correction = target * placed.inverse()
    for joint_id in range(1, model.njoints):
        if model.parents[joint_id] == 0:
            model.jointPlacements[joint_id] = correction * model.jointPlacements[joint_id]
    for frame_id in range(1, model.nframes):
        frame = model.frames[frame_id]
        if frame.parentJoint == 0:
            frame.placement = correction * frame.placement
            model.frames[frame_id] = frame
    model.gravity = pinocchio.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    if velocity_limits is not None:
        limits = _readonly(velocity_limits, (model.nv,), "velocity_limits")
        if np.any(limits <= 0):
            raise ConfigError(f"velocity_limits must be positive, got {limits.tolist()}")
        model.velocityLimit = np.array(limits)
    return model


def pinocchio_model(name: str, *, base_pose: Pose | pinocchio.SE3 | None = None) -> pinocchio.Model:
    """Return the pinocchio model of an arm, placed in MuJoCo's world frame.

    Args:
        name: one of :data:`ARMS`.
        base_pose: world pose of the base body ``link0`` (e.g. ``SceneNames.base_pose`` of a
            composed scene); ``None`` keeps the arm file's own placement (the origin), which is
            also the placement in ``assets/<arm>/scene.xml``.

    Returns:
        A fresh pinocchio model (nq = nv = 7, joint order ``joint1``..``joint7``) with the frame
        ``attachment_site`` at the flange and the arm's velocity limits in ``velocityLimit``.

    Raises:
        UnknownNameError: if ``name`` is not one of :data:`ARMS`.
        ConfigError: if ``base_pose`` is malformed.
    """
    spec = arm_spec(name)
    model = pinocchio_model_from_mjcf(
        spec.xml_path,
        base_pose=base_pose,
        root_body=spec.base_body,
        velocity_limits=spec.velocity_limits,
    )
    return model
