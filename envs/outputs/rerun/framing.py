"""Where the 3-D views of a task recording look from: the camera chosen from the task's geometry.

Three kinds of task, told apart by the run's ``info`` (:func:`frame_task`):

- ``plane``: the task draws in a plane (lasa-arm: ``plane_u``, ``plane_v`` in its config).
  The view faces the plane from the side away from the arm's base (:func:`face_on_camera`).
- ``surface``: the task works on a surface (polish: ``geometry.surface``, with its
  ``normal`` when tilted). The view looks down on the surface, tilted from its normal
  towards the side away from the arm's base, so the pattern lies between the camera and
  the arm (:func:`surface_camera`).
- ``reach``: anything else (reach past an obstacle). The view looks across the motion
  from its start to its target, from the side away from the base and from above, so the
  path's rise over the obstacle shows in profile (:func:`across_camera`).

In the first two the arm's wrist sits on the plane or the pattern whatever the camera, so
the arm is drawn translucent (:data:`ARM_ALPHA`). The views are framed on the task's
own points (:func:`focus_box`: pattern, demonstrations, starts, target, obstacles), not on
the whole tracking box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "ARM_ALPHA",
    "Framing",
    "across_camera",
    "camera",
    "face_on_camera",
    "focus_box",
    "frame_task",
    "plane_normal",
    "region",
    "surface_camera",
]

ARM_ALPHA = 0.45
"""Opacity of the arm in the views of a task that draws in a plane, its wrist on the plane."""
SURFACE_ARM_ALPHA = 0.15
REACH_ARM_ALPHA = 0.4
"""Opacity of the arm in a reach: seen across the motion, it arches over the path."""
"""Opacity of the arm over a polished surface: the wrist sits right over the pattern, wider
than it, and several of its geoms overlap there."""
FACE_ON_TILT = (0.5, 0.05)
"""Sideways and upward tilt of a face-on camera (fractions of the plane normal)."""
FACE_ON_DISTANCE = 1.15
"""Eye distance of a face-on camera, in units of the region's in-plane diagonal."""
SURFACE_TILT_DEG = 40.0
"""Angle between a surface camera's line of sight and the surface normal [deg]."""
SURFACE_DISTANCE = 1.45
"""Eye distance of a surface camera, in units of the focus box's diagonal."""
ACROSS_ELEVATION_DEG = 35.0
"""Elevation of a camera looking across a reach [deg above the horizontal]."""
ACROSS_DISTANCE = 1.45
"""Eye distance of a camera looking across a reach, in units of the focus box's diagonal."""
MIN_SPAN = 0.18
"""The smallest focus box diagonal [m] a camera frames (a tiny pattern keeps its context)."""
MARGIN = 0.02
"""Margin [m] around the task's points in :func:`focus_box`."""
OBSTACLE_BELOW = 0.06
"""How far [m] below the task's lowest point the focus box takes in an obstacle (a wall
standing on the table counts from just under the motion, not from the table top)."""

_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Framing:
    """How the 3-D views of one task recording look.

    Attributes:
        kind: ``"plane"``, ``"surface"`` or ``"reach"`` (see the module doc).
        eye: camera position (3,) [m].
        target: the point looked at (3,) [m].
        up: the view's up vector (3,).
        arm_alpha: opacity of the arm's geoms (0-1), None to draw them as in the model.
    """

    kind: str
    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    arm_alpha: float | None


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v


def _away(centre: np.ndarray, base: np.ndarray | None, normal: np.ndarray) -> np.ndarray:
    """The unit vector in the plane normal to ``normal`` from the base towards ``centre``
    (the world x axis, projected, if the base sits on the normal's line)."""
    origin = np.zeros(3) if base is None else np.asarray(base, dtype=float)
    h = centre - origin
    h = h - normal * float(h @ normal)
    if float(np.linalg.norm(h)) < 1e-6:
        h = np.array([1.0, 0.0, 0.0]) - normal * normal[0]
    return _unit(h)


def face_on_camera(
    lo: np.ndarray, hi: np.ndarray, normal: np.ndarray, base: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eye [m], look target [m] and up of a view nearly face-on to a plane with ``normal``
    (3,) through the region ``[lo, hi]`` (3,) [m]: from the side of the plane away from the
    arm's ``base`` (default the world origin), tilted a little sideways and from above
    (:data:`FACE_ON_TILT`) so that the arm behind the plane stays in context."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = 0.5 * (lo + hi)
    up = _UP.copy()
    n = _unit(np.asarray(normal, dtype=float).reshape(3))
    origin = np.zeros(3) if base is None else np.asarray(base, dtype=float)
    if float(n @ (centre - origin)) < 0.0:
        n = -n  # look from the side away from the arm, which stays behind the plane
    if abs(float(n @ up)) > 0.9:  # a (nearly) horizontal plane: "up" along the world x
        up = np.array([1.0, 0.0, 0.0])
    side = _unit(np.cross(up, n))
    lift = np.cross(n, side)
    direction = _unit(n + FACE_ON_TILT[0] * side + FACE_ON_TILT[1] * lift)
    ext = np.abs(hi - lo)
    span = float(np.linalg.norm(ext - np.abs(n) * (ext @ np.abs(n))))  # in-plane diagonal
    return centre + FACE_ON_DISTANCE * max(span, 0.05) * direction, centre, up


def surface_camera(
    lo: np.ndarray, hi: np.ndarray, normal: np.ndarray, base: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eye [m], look target [m] and up of a view down on a surface with ``normal`` (3,)
    around the focus box ``[lo, hi]`` (3,) [m]: :data:`SURFACE_TILT_DEG` off the normal
    (its upward side), towards the side away from the arm's ``base``, so the arm reaches
    in from the far side of the picture."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = 0.5 * (lo + hi)
    n = _unit(np.asarray(normal, dtype=float).reshape(3))
    if float(n @ _UP) < 0.0:
        n = -n
    t = math.radians(SURFACE_TILT_DEG)
    direction = _unit(math.cos(t) * n + math.sin(t) * _away(centre, base, n))
    span = max(float(np.linalg.norm(hi - lo)), MIN_SPAN)
    return centre + SURFACE_DISTANCE * span * direction, centre, _UP.copy()


def across_camera(
    lo: np.ndarray,
    hi: np.ndarray,
    motion: np.ndarray | None,
    base: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eye [m], look target [m] and up of a view across a reach of direction ``motion``
    (3,) (start to target) around the focus box ``[lo, hi]`` (3,) [m]: horizontal line of
    sight normal to the motion, on the side away from the arm's ``base``, raised by
    :data:`ACROSS_ELEVATION_DEG`. Without a motion (or a vertical one): from the side away
    from the base."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = 0.5 * (lo + hi)
    away = _away(centre, base, _UP)
    side = away
    if motion is not None:
        m = np.asarray(motion, dtype=float).reshape(3)
        m = m - _UP * float(m @ _UP)
        if float(np.linalg.norm(m)) > 1e-6:
            side = _unit(np.cross(_UP, _unit(m)))
            if float(side @ away) < 0.0:
                side = -side
    e = math.radians(ACROSS_ELEVATION_DEG)
    direction = _unit(math.cos(e) * side + math.sin(e) * _UP)
    span = max(float(np.linalg.norm(hi - lo)), MIN_SPAN)
    return centre + ACROSS_DISTANCE * span * direction, centre, _UP.copy()


def camera(
    lo: np.ndarray,
    hi: np.ndarray,
    normal: np.ndarray | None = None,
    base: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eye [m], look target [m] and up framing ``[lo, hi]`` (3,) [m]: face-on to a plane
    with ``normal`` (:func:`face_on_camera`), else from the side away from the ``base``
    and above (:func:`across_camera` without a motion)."""
    if normal is not None:
        return face_on_camera(lo, hi, normal, base)
    return across_camera(lo, hi, None, base)


# ---------------------------------------------------------------------------- from info
def _array(value: Any) -> np.ndarray | None:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr if arr.size and np.all(np.isfinite(arr)) else None


def _vector(value: Any) -> np.ndarray | None:
    arr = _array(value)
    return arr if arr is not None and arr.shape == (3,) else None


def region(info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """The task region ``info['region']`` as (lo (3,), hi (3,)) [m], or None."""
    arr = _array(info.get("region"))
    if arr is None or arr.shape != (2, 3):
        return None
    return np.minimum(arr[0], arr[1]), np.maximum(arr[0], arr[1])


def plane_normal(info: dict[str, Any]) -> np.ndarray | None:
    """The unit normal (3,) of the plane a task draws in, ``plane_u x plane_v`` of its
    config (lasa-arm), or None."""
    cfg = info.get("config")
    if not isinstance(cfg, dict):
        return None
    u, v = _vector(cfg.get("plane_u")), _vector(cfg.get("plane_v"))
    if u is None or v is None:
        return None
    n = np.cross(u, v)
    norm = float(np.linalg.norm(n))
    return n / norm if norm > 1e-9 else None


def surface_normal(info: dict[str, Any]) -> np.ndarray | None:
    """The unit normal (3,) of the surface a task works on (``geometry.surface.normal``;
    +z for a surface given without one, i.e. horizontal), or None without a surface."""
    geometry = info.get("geometry")
    surface = geometry.get("surface") if isinstance(geometry, dict) else None
    if not isinstance(surface, dict):
        return None
    n = _vector(surface.get("normal"))
    if n is None or float(np.linalg.norm(n)) < 1e-9:
        return _UP.copy()
    return _unit(n)


def _lookup(info: dict[str, Any], key: str) -> Any:
    """``key`` from ``info['geometry']``, else ``info``, else ``info['config']``."""
    for src in (info.get("geometry"), info, info.get("config")):
        if isinstance(src, dict) and key in src:
            return src[key]
    return None


_FOCUS_KEYS = (
    "pattern",
    "demonstrations",
    "target",
    "spot",
    "train_start_center",
    "eval_starts",
)
"""Point sets of a task's ``info`` the views are framed on."""


def _box_corners(obstacle: dict[str, Any]) -> np.ndarray | None:
    """The 8 corners (8, 3) [m] of an obstacle box ``{pos, size (half), quat (w x y z)}``."""
    pos, size = _vector(obstacle.get("pos")), _vector(obstacle.get("size"))
    if pos is None or size is None:
        return None
    q = _array(obstacle.get("quat"))
    w, x, y, z = (1.0, 0.0, 0.0, 0.0) if q is None or q.shape != (4,) else _unit(q)
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    return pos + (signs * size) @ rot.T


def focus_box(info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """The box (lo (3,), hi (3,)) [m] around the task's own points: pattern,
    demonstrations, target, spot, training start, evaluation starts (from the geometry,
    else the config) and the obstacles' boxes (from just under the lowest point up),
    grown by :data:`MARGIN`; the region
    (:func:`region`) when the task lists none of them, None without either."""
    points: list[np.ndarray] = []
    for key in _FOCUS_KEYS:
        arr = _array(_lookup(info, key))
        if arr is not None and arr.shape[-1] == 3:
            points.append(arr.reshape(-1, 3))
    boxes = _lookup(info, "obstacles")
    boxes = list(boxes) if isinstance(boxes, list) else []
    if not points and not boxes:
        return region(info)
    pts = np.vstack(points) if points else np.zeros((0, 3))
    floor = float(pts[:, 2].min()) - OBSTACLE_BELOW if len(pts) else -np.inf
    for box in boxes:
        corners = _box_corners(box) if isinstance(box, dict) else None
        if corners is not None:  # an obstacle's part near the task's points
            corners[:, 2] = np.maximum(corners[:, 2], floor)
            pts = np.vstack([pts, corners])
    return pts.min(axis=0) - MARGIN, pts.max(axis=0) + MARGIN


def frame_task(info: dict[str, Any], base: np.ndarray | None = None) -> Framing | None:
    """The views' framing of a task from its run ``info`` (``config``, ``geometry``,
    ``region``) and the arm's ``base`` position (3,) [m] (default the world origin);
    None when ``info`` gives nothing to frame."""
    box = focus_box(info)
    if box is None:
        return None
    lo, hi = box
    normal = plane_normal(info)
    if normal is not None:
        flat = region(info) or box  # the drawing plane's region
        eye, target, up = face_on_camera(*flat, normal, base)
        return Framing("plane", eye, target, up, ARM_ALPHA)
    surface = surface_normal(info)
    if surface is not None:
        eye, target, up = surface_camera(lo, hi, surface, base)
        return Framing("surface", eye, target, up, SURFACE_ARM_ALPHA)
    start = _vector(_lookup(info, "train_start_center"))
    goal = _vector(_lookup(info, "target"))
    motion = None if start is None or goal is None else goal - start
    eye, target, up = across_camera(lo, hi, motion, base)
    return Framing("reach", eye, target, up, REACH_ARM_ALPHA)
