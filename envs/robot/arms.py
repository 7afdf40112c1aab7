"""The arms of the suite: one frozen record per arm (:class:`ArmSpec`) and their pinocchio models.

Every fact of an arm is in its record in :data:`ARM_SPECS`: its MJCF files, its joint,
actuator, end-effector site and base names, its home pose, its published joint and velocity
limits, its tracking workspace, and its bodies and collision geoms (read from the MJCF: the
geoms of the MJCF default class ``collision``). Every list of arms is derived from that
registry: :data:`ARMS` and :func:`arm_names`, the tracking boxes ``WORKSPACES``
(``envs.robot.workspace``), the arms a task accepts (``envs.tasks.base.Task.arms``), the
scene's check, and the defaults of sweep specs and of ``lmds-bench suite --arms``. Adding an
arm is adding its MJCF folder to ``assets/`` and one record to ``_RECORDS`` below
(``docs/arms.md#armspec-one-record-per-arm``).

The MJCF files live in ``assets/<arm>/`` (``<arm>.xml`` the arm alone, ``scene.xml`` the arm on
a table); their numbers and sources are in each folder's README and in ``docs/arms.md``.

pinocchio reads the same MJCF (``pinocchio.buildModelFromMJCF``) but ignores the pose of the
file's root body (the base body ``link0``): every placement comes out relative to that body.
:func:`pinocchio_model` puts the base back where MuJoCo has it, so pinocchio's world frame is
MuJoCo's world frame.

MuJoCo and pinocchio are imported only by the functions that need them: importing this
module (the command-line parser does, for the arm names) reads the two small MJCF files with
the standard library's XML parser and loads neither simulator.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from envs.exceptions import ConfigError, UnknownNameError
from envs.robot._arm_mjcf import read_mjcf_arm
from envs.robot.assets import assets_dir
from envs.robot.workspace import WORKSPACES, WorkspaceBox

if TYPE_CHECKING:
    import pinocchio

__all__ = [
    "ARMS",
    "ARM_SPECS",
    "ASSETS_DIR",
    "WORKSPACES",
    "ArmSpec",
    "Pose",
    "arm_names",
    "arm_spec",
    "file_base_pose",
    "pinocchio_model",
    "pinocchio_model_from_mjcf",
    "read_mjcf_arm",
]

ASSETS_DIR = assets_dir()
"""Folder holding one sub-folder of MJCF files per arm."""

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")


def _readonly(values: object, shape: tuple[int, ...], what: str) -> np.ndarray:
    array = np.array(values, dtype=float)
    if array.shape != shape:
        raise ConfigError(f"{what} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{what} must be finite, got {array.tolist()}")
    array.setflags(write=False)
    return array


def _names(values: object, what: str) -> tuple[str, ...]:
    names = tuple(values) if isinstance(values, (tuple, list)) else ()
    if not names or not all(isinstance(v, str) and v for v in names):
        raise ConfigError(f"{what} must be a non-empty tuple of non-empty names, got {values!r}")
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"{what} names {duplicates} more than once")
    return names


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
        import pinocchio

        w, x, y, z = self.quat
        return pinocchio.SE3(pinocchio.Quaternion(w, x, y, z).toRotationMatrix(), self.pos.copy())

    @classmethod
    def from_se3(cls, placement: pinocchio.SE3) -> Pose:
        """Build a pose from a pinocchio ``SE3``."""
        import pinocchio

        q = pinocchio.Quaternion(placement.rotation)
        return cls(pos=np.array(placement.translation), quat=np.array([q.w, q.x, q.y, q.z]))


@dataclass(frozen=True, eq=False)
class ArmSpec:
    """Everything that is a fact of one arm (a frozen record; :data:`ARM_SPECS` holds them).

    Attributes:
        name: arm name, a key of :data:`ARM_SPECS` (letters, digits, ``_``, ``-``).
        xml_path: the arm's MJCF file (the arm alone, one file without ``<include>``).
        scene_path: the arm's scene MJCF (arm, table, floor, light).
        joint_names: the hinge joints, base to flange, shape (n,) (n = 7 for both arms).
        actuator_names: the position actuators, in joint order, shape (n,).
        site_name: end-effector site at the flange (also a frame of the pinocchio model).
        base_body: the arm's fixed base body (root body of ``xml_path``).
        keyframe: name of the home keyframe in ``xml_path``.
        home_q: joint positions of the home keyframe, shape (n,), in [rad], inside
            ``joint_limits``; also the IK's posture target and the scene's keyframe.
        joint_limits: (lower, upper) joint limits, shape (n, 2), in [rad], lower < upper.
        velocity_limits: joint speed limits, shape (n,), in [rad/s], positive.
        workspace: the documented tracking box of end-effector positions, base at the world
            origin, in [m] (:class:`envs.robot.workspace.WorkspaceBox`).
        body_names: the bodies of ``xml_path``, base to flange (read from the MJCF).
        collision_geoms: the arm's collision geoms, the geoms of ``xml_path`` whose MJCF
            default class is ``collision_class``, in the file's order (read from the MJCF;
            :func:`read_mjcf_arm`). A composed scene prefixes them
            (``SceneNames.arm_collision_geoms``); they are the arm side of the IK's
            obstacle avoidance, of the clearance and of the contact check.
        collision_class: the MJCF default class of the collision geoms.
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
    workspace: WorkspaceBox
    body_names: tuple[str, ...]
    collision_geoms: tuple[str, ...]
    collision_class: str = "collision"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ConfigError(
                "ArmSpec.name must be letters, digits, '_' or '-' starting with a letter "
                f"(no ',' or '/': it is a folder, a run key and a --arms item), got {self.name!r}"
            )
        object.__setattr__(self, "joint_names", _names(self.joint_names, "joint_names"))
        object.__setattr__(self, "actuator_names", _names(self.actuator_names, "actuator_names"))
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
        lower, upper = self.joint_limits.T
        if np.any(lower >= upper):
            raise ConfigError(
                f"joint_limits must have lower < upper, got {self.joint_limits.tolist()}"
            )
        if np.any(self.home_q < lower) or np.any(self.home_q > upper):
            raise ConfigError(
                f"home_q {self.home_q.tolist()} must lie inside joint_limits "
                f"{self.joint_limits.tolist()}"
            )
        if np.any(self.velocity_limits <= 0):
            raise ConfigError(
                f"velocity_limits must be positive, got {self.velocity_limits.tolist()}"
            )
        if not isinstance(self.workspace, WorkspaceBox):
            raise ConfigError(
                f"workspace must be an envs.robot.workspace.WorkspaceBox, "
                f"got {type(self.workspace)!r}"
            )
        object.__setattr__(self, "body_names", _names(self.body_names, "body_names"))
        if self.base_body not in self.body_names:
            raise ConfigError(
                f"base_body {self.base_body!r} is not one of the bodies {list(self.body_names)}"
            )
        object.__setattr__(self, "collision_geoms", _names(self.collision_geoms, "collision_geoms"))

    @property
    def nq(self) -> int:
        """Number of joints (7)."""
        return len(self.joint_names)


_DEG = np.pi / 180.0


def _record(
    name: str,
    *,
    home_q: tuple[float, ...],
    joint_limits: tuple[tuple[float, float], ...],
    velocity_limits: tuple[float, ...],
    workspace: WorkspaceBox,
    collision_class: str = "collision",
) -> ArmSpec:
    """One arm's record: the facts given here, the files and names of ``assets/<name>/``."""
    folder = ASSETS_DIR / name
    xml_path = folder / f"{name}.xml"
    return ArmSpec(
        name=name,
        xml_path=xml_path,
        scene_path=folder / "scene.xml",
        joint_names=tuple(f"joint{i}" for i in range(1, 8)),
        actuator_names=tuple(f"actuator{i}" for i in range(1, 8)),
        site_name="attachment_site",
        base_body="link0",
        keyframe="home",
        home_q=np.array(home_q),
        joint_limits=np.array(joint_limits),
        velocity_limits=np.array(velocity_limits),
        workspace=workspace,
        collision_class=collision_class,
        **read_mjcf_arm(xml_path, collision_class),
    )


# Published numbers (docs/arms.md; the README of each assets/ folder says where they come
# from). Workspaces: arm base at the world origin on the table top (z = 0), flange held
# pointing down as at ``home``; measured (benchmarks/workspace.py, docs/controller.md):
# inside these boxes the controller tracks straight lines and circles without saturating.
_RECORDS = (
    _record(
        "wam",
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
        workspace=WorkspaceBox(center=(0.56, 0.0, 0.32), half_size=(0.15, 0.20, 0.15)),
    ),
    _record(
        "kuka",
        home_q=(0.0, 0.7, 0.0, 1.55, 0.0, 0.8916, 0.0),
        # LBR iiwa 14 R820: ±170, ±120, ±170, ±120, ±170, ±120, ±175 deg, written in the MJCF
        # with 5 decimals (2.96706, 2.0944, 3.05433 rad).
        joint_limits=tuple(
            (-round(d * _DEG, 5), round(d * _DEG, 5)) for d in (170, 120, 170, 120, 170, 120, 175)
        ),
        velocity_limits=tuple(d * _DEG for d in (85, 85, 100, 75, 130, 135, 135)),
        workspace=WorkspaceBox(center=(0.58, 0.0, 0.30), half_size=(0.12, 0.20, 0.13)),
    ),
)


def _registry(records: tuple[ArmSpec, ...]) -> Mapping[str, ArmSpec]:
    names = [r.name for r in records]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"arm records {duplicates} are given more than once")
    return MappingProxyType({r.name: r for r in records})


ARM_SPECS: Mapping[str, ArmSpec] = _registry(_RECORDS)
"""The registry: arm name -> its :class:`ArmSpec` (read-only, in the suite's order)."""

ARMS: tuple[str, ...] = tuple(ARM_SPECS)
"""Names of the arms (``ARM_SPECS``' keys), valid arguments of :func:`arm_spec` and
:func:`pinocchio_model`."""


def arm_names() -> tuple[str, ...]:
    """The names of the arms, in the registry's order (:data:`ARMS`)."""
    return ARMS


def arm_spec(name: str) -> ArmSpec:
    """Return the record of an arm.

    Args:
        name: one of :data:`ARMS`.

    Returns:
        The arm's :class:`ArmSpec` (the registry's object: frozen, shared).

    Raises:
        UnknownNameError: if ``name`` is not one of :data:`ARMS` (the message lists them).
    """
    spec = ARM_SPECS.get(name) if isinstance(name, str) else None
    if spec is None:
        raise UnknownNameError(f"unknown arm {name!r}; available: {', '.join(ARMS)}")
    return spec


def _as_se3(base_pose: Pose | pinocchio.SE3) -> pinocchio.SE3:
    import pinocchio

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
    import mujoco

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
        The pose of ``link0`` in the arm file's world frame (the identity for every arm here).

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
    import pinocchio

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
