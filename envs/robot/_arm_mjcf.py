"""An arm's bodies and collision geoms, read from its MJCF file with the standard library.

:func:`read_mjcf_arm` fills ``envs.robot.arms.ArmSpec.body_names`` and
``ArmSpec.collision_geoms`` when the arm registry is built. It uses ``xml.etree`` rather
than MuJoCo so that reading the registry (the command-line parser does, for the arm names)
loads no simulator; ``tests/envs/robot/test_arm_spec.py`` checks that MuJoCo's own reading
of the files (``mujoco.MjSpec``) gives the same geoms.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from envs.exceptions import ConfigError, NotFoundError

__all__ = ["read_mjcf_arm"]


def read_mjcf_arm(path: str | Path, collision_class: str = "collision") -> dict[str, Any]:
    """Read an arm's bodies and collision geoms from its MJCF file.

    A geom's default class follows MJCF's rule: its ``class`` attribute, else the
    ``childclass`` of its nearest enclosing ``body`` or ``frame`` that sets one, else
    ``main``. The collision geoms are the geoms of class ``collision_class``.

    Args:
        path: the arm's MJCF file (one file: ``<include>`` is refused).
        collision_class: the default class of the collision geoms.

    Returns:
        ``{"body_names": ..., "collision_geoms": ...}``, two tuples of names in the
        file's order (for a chain, base to flange; a body's own geoms before its child's).

    Raises:
        NotFoundError: the file does not exist.
        ConfigError: the file is unreadable or not XML, has an ``<include>`` or no
            ``<worldbody>``, a body or a collision geom without a name, or no geom of
            class ``collision_class``.
    """
    path = Path(path)
    if not path.is_file():
        raise NotFoundError(
            f"the arm's MJCF {path} is missing (a broken checkout or installation: "
            "reinstall lmds-bench)"
        )
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(f"cannot read the arm's MJCF {path}: {exc}") from exc
    if root.find(".//include") is not None:
        raise ConfigError(f"{path} has an <include>; an arm's MJCF must be one file")
    world = root.find("worldbody")
    if world is None:
        raise ConfigError(f"{path} has no <worldbody>")
    bodies: list[str] = []
    geoms: list[str] = []

    def walk(element: ET.Element, inherited: str) -> None:
        dclass = element.get("childclass", inherited)
        for child in element:
            if child.tag in ("body", "frame"):
                if child.tag == "body":
                    name = child.get("name")
                    if not name:
                        raise ConfigError(f"{path}: every body of an arm needs a name")
                    bodies.append(name)
                walk(child, dclass)
            elif child.tag == "geom" and child.get("class", dclass) == collision_class:
                name = child.get("name")
                if not name:
                    raise ConfigError(
                        f"{path}: a geom of class {collision_class!r} has no name "
                        "(the obstacle checks select the arm's geoms by name)"
                    )
                geoms.append(name)

    walk(world, "main")
    if not geoms:
        raise ConfigError(
            f"{path} has no geom of default class {collision_class!r}; "
            "give the arm's collision geoms that class"
        )
    return {"body_names": tuple(bodies), "collision_geoms": tuple(geoms)}
