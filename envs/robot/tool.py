"""A compliant contact tool at the arm's flange and the force it feels from a surface.

:class:`ToolSpec` describes the tool: a stick along the end-effector site's z axis (the
axis pointing down at ``home``) ending in a collision sphere, the only part of the tool
that touches anything. The stick slides along that axis on a passive spring-damper (a
slide joint ``tool_slide``: stiffness ``stiffness``, damping ``damping``, travel
``travel``), as the compliant pad or spring-loaded spindle of a polishing tool: pressed
with 10 N it gives 10 / ``stiffness`` m, so that the contact force varies smoothly with
the arm's position instead of jumping with fractions of a millimetre (a stiff position
servo on a rigid contact chatters; measured in docs/tasks.md). :func:`add_tool` puts it
on the arm's last body before the arm is attached to a scene
(:func:`envs.robot.scene.build_scene` calls it when ``SceneConfig.tool`` is set). The
tool's small mass (``mass``) is not in the arm's pinocchio model.

:class:`ContactForce` measures the force between the tool's sphere and one surface geom
from MuJoCo's contacts (``mj_contactForce``): the sum of the contacts' normal components
[N], the total force on the tool in the world frame and the force-weighted contact point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import mujoco
import numpy as np

from envs.exceptions import ConfigError

__all__ = ["TOOL_JOINT", "TOOL_TIP", "ContactForce", "ForceReading", "ToolSpec", "add_tool"]

TOOL_TIP = "tool_tip"
"""Name of the tool's collision sphere (prefixed with the arm's prefix in a scene)."""
TOOL_JOINT = "tool_slide"
"""Name of the tool's passive slide joint (prefixed with the arm's prefix in a scene)."""


@dataclass(frozen=True)
class ToolSpec:
    """A tool: a stick of ``length`` along the site's z axis, ending in a sphere.

    Attributes:
        length: distance from the end-effector site to the sphere's centre at rest [m].
        radius: radius of the sphere [m] (the stick is drawn thinner).
        stiffness: spring stiffness of the slide [N/m].
        damping: damping of the slide [N s/m].
        mass: mass of the sliding part [kg].
        travel: the slide's range each way from rest [m].
        friction: sliding friction coefficient of the sphere (it has contact priority,
            so its friction is the contact's) [-].
        solref: MuJoCo contact solref (time constant [s], damping ratio) of the sphere.
        solimp: MuJoCo contact solimp (dmin, dmax, width [m], midpoint, power).
        rgba: colour of the tool.
    """

    length: float = 0.06
    radius: float = 0.01
    stiffness: float = 2000.0
    damping: float = 30.0
    mass: float = 0.1
    travel: float = 0.02
    friction: float = 0.1
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.1, 0.95, 0.001, 0.5, 2.0)
    rgba: tuple[float, float, float, float] = (0.85, 0.85, 0.2, 1.0)

    def __post_init__(self) -> None:
        for name in ("length", "radius", "friction", "stiffness", "damping", "mass", "travel"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"tool {name} must be a positive finite number, got {v!r}")
        if len(self.solref) != 2 or not all(math.isfinite(v) for v in self.solref):
            raise ConfigError(f"tool solref must be 2 finite numbers, got {self.solref!r}")
        if self.solref[0] < 0.004:
            raise ConfigError(
                f"tool solref time constant must be >= 0.004 s (twice the 2 ms timestep), "
                f"got {self.solref[0]}"
            )
        if len(self.solimp) != 5 or not all(math.isfinite(v) for v in self.solimp):
            raise ConfigError(f"tool solimp must be 5 finite numbers, got {self.solimp!r}")
        if len(self.rgba) != 4 or not all(0.0 <= v <= 1.0 for v in self.rgba):
            raise ConfigError(f"tool rgba must be 4 numbers in [0, 1], got {self.rgba!r}")


def add_tool(arm: Any, site_name: str, tool: ToolSpec) -> None:
    """Add the tool to an arm's MJCF (before it is attached to a scene).

    Adds a body ``tool`` at the end-effector site (on the site's body, same frame
    orientation) with the slide joint :data:`TOOL_JOINT` along the site's z axis, the
    stick and the collision sphere :data:`TOOL_TIP` ``length`` along that axis.

    Args:
        arm: the arm's ``mjcf.RootElement``.
        site_name: the end-effector site (unprefixed).
        tool: the tool.
    """
    site = arm.find("site", site_name)
    base = np.zeros(3) if site.pos is None else np.asarray(site.pos, dtype=float)
    body = site.parent.add("body", name="tool", pos=tuple(base))
    r = tool.radius
    body.add(
        "joint",
        name=TOOL_JOINT,
        type="slide",
        axis=(0, 0, 1),
        stiffness=tool.stiffness,
        damping=tool.damping,
        range=(-tool.travel, tool.travel),
        armature=0.0,
    )
    body.add(
        "inertial",
        pos=(0, 0, tool.length),
        mass=tool.mass,
        diaginertia=(tool.mass * r * r,) * 3,
    )
    body.add(
        "geom",
        name="tool_stick",
        type="capsule",
        fromto=(0, 0, 0.005, 0, 0, tool.length - r),
        size=(r * 0.5,),
        rgba=tool.rgba,
        contype=0,
        conaffinity=0,
        mass=0,
        group=2,
    )
    body.add(
        "geom",
        name=TOOL_TIP,
        type="sphere",
        pos=(0, 0, tool.length),
        size=(r,),
        rgba=tool.rgba,
        friction=(tool.friction, 0.005, 0.0001),
        priority=1,
        solref=tool.solref,
        solimp=tool.solimp,
        mass=0,
    )


class ForceReading(NamedTuple):
    """One force measurement.

    Attributes:
        normal: sum of the contacts' normal force components [N] (>= 0; 0 without contact).
        vector: total force of the surface on the tool, world frame, (3,) [N].
        point: force-weighted mean contact point, world frame, (3,) [m] (NaN without contact).
        n_contacts: contacts between the tool and the surface.
    """

    normal: float
    vector: np.ndarray
    point: np.ndarray
    n_contacts: int


class ContactForce:
    """The force between the tool's sphere and a surface geom, from MuJoCo's contacts.

    Args:
        model: the compiled scene.
        data: its data (read after each physics step).
        tool_geom: the tool sphere's geom name (prefixed).
        surface_geom: the surface's geom name.
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, tool_geom: str, surface_geom: str
    ) -> None:
        self.model = model
        self.data = data
        self.tool = model.geom(tool_geom).id
        self.surface = model.geom(surface_geom).id
        self._f = np.zeros(6)

    def read(self) -> ForceReading:
        """The force now (the contacts of the last ``mj_step``/``mj_forward``)."""
        m, d = self.model, self.data
        total = np.zeros(3)
        point = np.zeros(3)
        normal = 0.0
        count = 0
        ncon = d.ncon
        contacts = d.contact if ncon else None
        tool, surface = self.tool, self.surface
        mine = [
            i
            for i, (g1, g2) in enumerate(contacts.geom.tolist() if ncon else ())
            if (g1 == tool and g2 == surface) or (g1 == surface and g2 == tool)
        ]
        if mine:
            frames, positions, geom2 = contacts.frame, contacts.pos, contacts.geom[:, 1]
        for i in mine:
            mujoco.mj_contactForce(m, d, i, self._f)
            frame = frames[i].reshape(3, 3)  # rows: normal (geom1 -> geom2), tangents
            world = frame.T @ self._f[:3]  # force of geom1 on geom2
            if int(geom2[i]) != tool:
                world = -world
            total += world
            fn = float(self._f[0])
            normal += fn
            point += fn * positions[i]
            count += 1
        where = point / normal if normal > 0 else np.full(3, np.nan)
        return ForceReading(normal, total, where, count)
