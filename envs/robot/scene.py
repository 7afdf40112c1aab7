"""Task scenes composed from parts with ``dm_control.mjcf``.

A scene is an arm (attached under the prefix ``<SceneConfig.prefix>/``), a table, static box
obstacles, target marker sites and an optional polishing surface (a thin box), all described
by a frozen :class:`SceneConfig`. The default world frame matches ``assets/<arm>/scene.xml``:
origin at the arm base standing on the table top (z = 0), floor at z = -0.75 m.

Example:
    >>> scene = build_scene(SceneConfig(arm="kuka", targets=(TargetSpec("goal", (0.5, 0, 0.2)),)))
    >>> model = compile_scene(scene.root)
    >>> model.site(scene.names.site).id  # "arm/attachment_site"
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field

import mujoco
import numpy as np

# The suite never renders through dm_control; without a display its default OpenGL
# probe warns (GLFW: no DISPLAY). A user's own MUJOCO_GL setting wins.
os.environ.setdefault("MUJOCO_GL", "disable")

from dm_control import mjcf

from envs.exceptions import ConfigError
from envs.robot.arms import Pose, arm_spec, file_base_pose
from envs.robot.tool import TOOL_TIP, ToolSpec, add_tool

__all__ = [
    "BoxSpec",
    "ComposedScene",
    "SceneConfig",
    "SceneNames",
    "SurfaceSpec",
    "TableSpec",
    "TargetSpec",
    "build_scene",
    "compile_scene",
    "scene_names",
]

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")
_RESERVED = ("floor", "table_top", "table_leg1", "table_leg2", "table_leg3", "table_leg4")


def _vector(value: object, n: int, what: str, *, positive: bool = False) -> tuple[float, ...]:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{what} must be {n} numbers, got {value!r}") from exc
    if array.shape != (n,):
        raise ConfigError(f"{what} must be {n} numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{what} must be finite, got {array.tolist()}")
    if positive and np.any(array <= 0):
        raise ConfigError(f"{what} must be positive, got {array.tolist()}")
    return tuple(float(v) for v in array)


def _scalar(value: object, what: str, *, positive: bool = True) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{what} must be a number, got {value!r}") from exc
    if not math.isfinite(number) or (positive and number <= 0):
        kind = "a positive finite number" if positive else "a finite number"
        raise ConfigError(f"{what} must be {kind}, got {value!r}")
    return number


def _unit_quat(value: object, what: str) -> tuple[float, ...]:
    quat = np.asarray(_vector(value, 4, what))
    norm = float(np.linalg.norm(quat))
    if norm < 1e-9:
        raise ConfigError(f"{what} must be a non-zero quaternion (w, x, y, z), got {value!r}")
    return tuple(float(v) for v in quat / norm)


def _rgba(value: object, what: str) -> tuple[float, ...]:
    rgba = _vector(value, 4, what)
    if min(rgba) < 0 or max(rgba) > 1:
        raise ConfigError(f"{what} components must be in [0, 1], got {list(rgba)}")
    return rgba


def _check_name(name: object, what: str) -> None:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError(
            f"{what} must be a name of letters, digits, '_' or '-' starting with a letter "
            f"(no '/'), got {name!r}"
        )


@dataclass(frozen=True)
class BoxSpec:
    """A static box obstacle (a collision geom).

    Attributes:
        name: geom name in the scene (not prefixed).
        pos: centre, shape (3,), in [m], world frame.
        size: half-extents, shape (3,), in [m], positive.
        rgba: colour, shape (4,), in [0, 1].
        quat: orientation (w, x, y, z), shape (4,); normalised on construction.
    """

    name: str
    pos: tuple[float, ...]
    size: tuple[float, ...]
    rgba: tuple[float, ...] = (0.8, 0.3, 0.3, 1.0)
    quat: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        _check_name(self.name, "BoxSpec.name")
        object.__setattr__(self, "pos", _vector(self.pos, 3, f"box {self.name!r} pos"))
        object.__setattr__(
            self, "size", _vector(self.size, 3, f"box {self.name!r} size", positive=True)
        )
        object.__setattr__(self, "rgba", _rgba(self.rgba, f"box {self.name!r} rgba"))
        object.__setattr__(self, "quat", _unit_quat(self.quat, f"box {self.name!r} quat"))


@dataclass(frozen=True)
class SurfaceSpec(BoxSpec):
    """A polishing surface: a thin collision box (same fields as :class:`BoxSpec`)."""

    name: str = "surface"
    pos: tuple[float, ...] = (0.55, 0.0, 0.1)
    size: tuple[float, ...] = (0.15, 0.15, 0.005)
    rgba: tuple[float, ...] = (0.6, 0.6, 0.65, 1.0)


@dataclass(frozen=True)
class TargetSpec:
    """A target marker: a visual-only sphere site.

    Attributes:
        name: site name in the scene (not prefixed).
        pos: position, shape (3,), in [m], world frame.
        radius: marker radius in [m], positive.
        rgba: colour, shape (4,), in [0, 1].
    """

    name: str
    pos: tuple[float, ...]
    radius: float = 0.02
    rgba: tuple[float, ...] = (0.1, 0.8, 0.2, 0.6)

    def __post_init__(self) -> None:
        _check_name(self.name, "TargetSpec.name")
        object.__setattr__(self, "pos", _vector(self.pos, 3, f"target {self.name!r} pos"))
        object.__setattr__(self, "radius", _scalar(self.radius, f"target {self.name!r} radius"))
        object.__setattr__(self, "rgba", _rgba(self.rgba, f"target {self.name!r} rgba"))


@dataclass(frozen=True)
class TableSpec:
    """A table: a box top on four legs, and the floor under it.

    Attributes:
        center: (x, y) of the top's centre, shape (2,), in [m].
        half_size: (x, y) half-extents of the top, shape (2,), in [m], positive.
        top_z: height of the top surface in [m] (the floor is ``height`` below it).
        thickness: thickness of the top in [m], positive.
        height: floor-to-top height in [m], larger than ``thickness``.
        rgba: colour, shape (4,), in [0, 1].
    """

    center: tuple[float, ...] = (0.4, 0.0)
    half_size: tuple[float, ...] = (0.6, 0.6)
    top_z: float = 0.0
    thickness: float = 0.04
    height: float = 0.75
    rgba: tuple[float, ...] = (0.55, 0.42, 0.3, 1.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector(self.center, 2, "table center"))
        object.__setattr__(
            self, "half_size", _vector(self.half_size, 2, "table half_size", positive=True)
        )
        object.__setattr__(self, "top_z", _scalar(self.top_z, "table top_z", positive=False))
        object.__setattr__(self, "thickness", _scalar(self.thickness, "table thickness"))
        object.__setattr__(self, "height", _scalar(self.height, "table height"))
        object.__setattr__(self, "rgba", _rgba(self.rgba, "table rgba"))
        if self.height <= self.thickness:
            raise ConfigError(
                f"table height ({self.height} m) must exceed its thickness ({self.thickness} m)"
            )


@dataclass(frozen=True)
class SceneConfig:
    """What a task scene is made of.

    Attributes:
        arm: arm name, one of ``envs.robot.arms.ARMS`` (the registry of ``ArmSpec`` records).
        prefix: model name of the attached arm; its names become ``<prefix>/<name>``.
        base_pos: world position of the frame the arm is attached at, shape (3,), in [m]
            (default: on the table top at the origin). The arm files put ``link0`` at their
            origin, so this is also the position of the base body ``link0``.
        base_quat: world orientation (w, x, y, z) of that frame, shape (4,).
        table: the table (and floor), or ``None`` for neither.
        obstacles: static boxes.
        targets: target marker sites.
        surface: the polishing surface, or ``None``.
        tool: a contact tool at the flange (:mod:`envs.robot.tool`), or ``None``.
        timestep: simulation time step in [s].
    """

    arm: str = "kuka"
    prefix: str = "arm"
    base_pos: tuple[float, ...] = (0.0, 0.0, 0.0)
    base_quat: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
    table: TableSpec | None = field(default_factory=TableSpec)
    obstacles: tuple[BoxSpec, ...] = ()
    targets: tuple[TargetSpec, ...] = ()
    surface: SurfaceSpec | None = None
    timestep: float = 0.002
    tool: ToolSpec | None = None

    def __post_init__(self) -> None:
        arm_spec(self.arm)  # UnknownNameError listing the registry's arms
        _check_name(self.prefix, "SceneConfig.prefix")
        object.__setattr__(self, "base_pos", _vector(self.base_pos, 3, "base_pos"))
        object.__setattr__(self, "base_quat", _unit_quat(self.base_quat, "base_quat"))
        object.__setattr__(self, "timestep", _scalar(self.timestep, "timestep"))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "targets", tuple(self.targets))
        if self.table is not None and not isinstance(self.table, TableSpec):
            raise ConfigError(f"table must be a TableSpec or None, got {type(self.table)!r}")
        for box in self.obstacles:
            if not isinstance(box, BoxSpec):
                raise ConfigError(f"obstacles must be BoxSpec instances, got {type(box)!r}")
        for target in self.targets:
            if not isinstance(target, TargetSpec):
                raise ConfigError(f"targets must be TargetSpec instances, got {type(target)!r}")
        if self.surface is not None and not isinstance(self.surface, SurfaceSpec):
            raise ConfigError(f"surface must be a SurfaceSpec or None, got {type(self.surface)!r}")
        if self.tool is not None and not isinstance(self.tool, ToolSpec):
            raise ConfigError(f"tool must be a ToolSpec or None, got {type(self.tool)!r}")
        geoms = [box.name for box in self.obstacles]
        if self.surface is not None:
            geoms.append(self.surface.name)
        for names, kind in (
            (geoms, "obstacle/surface geom"),
            ([t.name for t in self.targets], "target site"),
        ):
            duplicates = sorted({n for n in names if names.count(n) > 1})
            if duplicates:
                raise ConfigError(f"duplicate {kind} names: {duplicates}")
        clashes = sorted(set(geoms) & set(_RESERVED))
        if clashes:
            raise ConfigError(f"names {clashes} are reserved for the table; reserved: {_RESERVED}")

    @property
    def base_pose(self) -> Pose:
        """World pose of the frame the arm is attached at (``base_pos``, ``base_quat``)."""
        return Pose(pos=np.array(self.base_pos), quat=np.array(self.base_quat))


@dataclass(frozen=True)
class SceneNames:
    """Names in a composed scene, ready for MuJoCo, mink and pinocchio.

    Arm names carry the prefix (``arm/joint1``); scene parts keep the names of their specs.

    Attributes:
        arm: arm name.
        prefix: the arm's name prefix including the trailing ``/``.
        joints: the arm's 7 joints, base to flange.
        actuators: the arm's 7 actuators.
        site: end-effector site (``<prefix>attachment_site``).
        base_body: the arm's base body (``<prefix>link0``).
        arm_bodies: the arm's bodies, base to flange (``ArmSpec.body_names``).
        arm_collision_geoms: the arm's collision geoms (``ArmSpec.collision_geoms``: the
            geoms of its MJCF's ``collision`` class), the arm side of the IK's obstacle
            avoidance, of the clearance and of the contact check.
        keyframe: the scene's home keyframe (arm at ``home``).
        base_pose: world pose of ``base_body`` (pass to ``envs.robot.arms.pinocchio_model``).
        obstacle_geoms: obstacle box geoms.
        target_sites: target marker sites.
        surface_geom: the polishing surface geom, or ``None``.
        table_geoms: table geoms (top and legs), empty without a table.
        floor_geom: the floor plane, or ``None`` without a table.
        tool_geom: the tool's collision sphere, or ``None`` without a tool.
    """

    arm: str
    prefix: str
    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    site: str
    base_body: str
    arm_bodies: tuple[str, ...]
    arm_collision_geoms: tuple[str, ...]
    keyframe: str
    base_pose: Pose
    obstacle_geoms: tuple[str, ...]
    target_sites: tuple[str, ...]
    surface_geom: str | None
    table_geoms: tuple[str, ...]
    floor_geom: str | None
    tool_geom: str | None = None


@dataclass(frozen=True)
class ComposedScene:
    """A composed scene: the MJCF root (editable before compiling) and its names.

    Attributes:
        root: the dm_control ``mjcf.RootElement``.
        names: the :class:`SceneNames` of the scene.
        config: the config it was built from.
    """

    root: mjcf.RootElement
    names: SceneNames
    config: SceneConfig


def scene_names(config: SceneConfig) -> SceneNames:
    """Return the names a scene built from ``config`` has (without building it).

    Args:
        config: the scene config.

    Returns:
        The scene's :class:`SceneNames`.
    """
    spec = arm_spec(config.arm)
    p = f"{config.prefix}/"
    table = config.table is not None
    return SceneNames(
        arm=config.arm,
        prefix=p,
        joints=tuple(p + n for n in spec.joint_names),
        actuators=tuple(p + n for n in spec.actuator_names),
        site=p + spec.site_name,
        base_body=p + spec.base_body,
        arm_bodies=tuple(p + n for n in spec.body_names),
        arm_collision_geoms=tuple(p + n for n in spec.collision_geoms),
        keyframe=spec.keyframe,
        base_pose=Pose.from_se3(config.base_pose.to_se3() * file_base_pose(config.arm).to_se3()),
        obstacle_geoms=tuple(box.name for box in config.obstacles),
        target_sites=tuple(t.name for t in config.targets),
        surface_geom=config.surface.name if config.surface is not None else None,
        table_geoms=_RESERVED[1:] if table else (),
        floor_geom="floor" if table else None,
        tool_geom=p + TOOL_TIP if config.tool is not None else None,
    )


def _add_table(root: mjcf.RootElement, table: TableSpec) -> None:
    root.asset.add(
        "texture",
        name="groundplane",
        type="2d",
        builtin="checker",
        mark="edge",
        rgb1=(0.2, 0.3, 0.4),
        rgb2=(0.1, 0.2, 0.3),
        markrgb=(0.8, 0.8, 0.8),
        width=300,
        height=300,
    )
    root.asset.add(
        "material",
        name="groundplane",
        texture="groundplane",
        texuniform=True,
        texrepeat=(5, 5),
        reflectance=0.2,
    )
    floor_z = table.top_z - table.height
    root.worldbody.add(
        "geom",
        name="floor",
        type="plane",
        size=(0, 0, 0.05),
        pos=(0, 0, floor_z),
        material="groundplane",
    )
    cx, cy = table.center
    hx, hy = table.half_size
    root.worldbody.add(
        "geom",
        name="table_top",
        type="box",
        size=(hx, hy, table.thickness / 2),
        pos=(cx, cy, table.top_z - table.thickness / 2),
        rgba=table.rgba,
    )
    leg = min(0.03, hx / 4, hy / 4)
    leg_half = (table.height - table.thickness) / 2
    corners = ((1, 1), (1, -1), (-1, 1), (-1, -1))
    for i, (sx, sy) in enumerate(corners, start=1):
        root.worldbody.add(
            "geom",
            name=f"table_leg{i}",
            type="box",
            size=(leg, leg, leg_half),
            pos=(cx + sx * (hx - 2 * leg), cy + sy * (hy - 2 * leg), floor_z + leg_half),
            rgba=table.rgba,
        )


def build_scene(config: SceneConfig | None = None) -> ComposedScene:
    """Compose a task scene.

    Args:
        config: what the scene holds; ``None`` for ``SceneConfig()`` (the KUKA arm on the table).

    Returns:
        The :class:`ComposedScene` (mjcf root, names, config). The scene has one keyframe,
        ``home``, with the arm at its home pose (qpos and ctrl).
    """
    config = SceneConfig() if config is None else config
    spec = arm_spec(config.arm)
    names = scene_names(config)

    root = mjcf.RootElement(model=f"{config.arm}_task_scene")
    root.compiler.angle = "radian"
    root.compiler.autolimits = True
    root.option.timestep = config.timestep
    root.option.integrator = "implicitfast"
    root.statistic.center = (0.4, 0.0, 0.2)
    root.statistic.extent = 1.2
    root.visual.headlight.diffuse = (0.6, 0.6, 0.6)
    root.visual.headlight.ambient = (0.3, 0.3, 0.3)
    root.visual.headlight.specular = (0, 0, 0)
    root.worldbody.add("light", pos=(0, 0, 2.5), dir=(0, 0, -1), directional=True)
    if config.table is not None:
        _add_table(root, config.table)

    arm = mjcf.from_path(str(spec.xml_path))
    arm.model = config.prefix
    if config.tool is not None:
        add_tool(arm, spec.site_name, config.tool)
    for key in list(arm.keyframe.key):  # the scene gets its own keyframe below
        key.remove()
    frame = root.attach(arm)
    frame.pos = config.base_pos
    frame.quat = config.base_quat

    for box in config.obstacles:
        root.worldbody.add(
            "geom",
            name=box.name,
            type="box",
            pos=box.pos,
            quat=box.quat,
            size=box.size,
            rgba=box.rgba,
        )
    if config.surface is not None:
        s = config.surface
        root.worldbody.add(
            "geom", name=s.name, type="box", pos=s.pos, quat=s.quat, size=s.size, rgba=s.rgba
        )
    for target in config.targets:
        root.worldbody.add(
            "site",
            name=target.name,
            type="sphere",
            pos=target.pos,
            size=(target.radius,),
            rgba=target.rgba,
            group=1,
        )
    home = tuple(float(v) for v in spec.home_q)
    qpos = home if config.tool is None else (*home, 0.0)  # the tool's slide at rest
    root.keyframe.add("key", name=names.keyframe, qpos=qpos, ctrl=home)
    return ComposedScene(root=root, names=names, config=config)


def compile_scene(root: mjcf.RootElement) -> mujoco.MjModel:
    """Compile a composed scene to a MuJoCo model.

    Args:
        root: the mjcf root of a :class:`ComposedScene` (possibly edited).

    Returns:
        The compiled ``mujoco.MjModel``.
    """
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
