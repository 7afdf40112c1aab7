"""Geometry and transforms in a task recording: the scene's geoms, bodies and task shapes.

:class:`SceneGeometry` turns a MuJoCo model into rerun archetypes once (static geoms in
their body frames, static body transforms, target sites) and knows which bodies move,
so that the per-step transforms can be sent as columns
(:func:`envs.outputs.rerun.series.flush_steps`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from envs.outputs.rerun.recording import part, quat_xyzw

if TYPE_CHECKING:
    import mujoco
    import rerun as rr

__all__ = [
    "LABEL_GAP",
    "Labels",
    "SceneGeometry",
    "arm_base",
    "geom_archetype",
    "log_scene",
    "log_task_geometry",
    "near",
    "site_labels",
    "task_points",
]


def geom_archetype(
    gtype: int, size: np.ndarray, pos: np.ndarray, quat_wxyz: np.ndarray, rgba: np.ndarray
) -> Any | None:
    """The rerun archetype of one MuJoCo geom in its parent frame, or None (plane, mesh...)."""
    import mujoco
    import rerun as rr

    q = quat_xyzw(quat_wxyz)
    color = (np.clip(rgba, 0, 1) * 255).round().astype(np.uint8)
    g = mujoco.mjtGeom
    if gtype == g.mjGEOM_SPHERE:
        r = float(size[0])
        return rr.Ellipsoids3D(
            half_sizes=[[r, r, r]],
            centers=[pos],
            quaternions=[q],
            colors=[color],
            fill_mode="solid",
        )
    if gtype == g.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(
            half_sizes=[size[:3]],
            centers=[pos],
            quaternions=[q],
            colors=[color],
            fill_mode="solid",
        )
    if gtype == g.mjGEOM_CAPSULE:
        r, h = float(size[0]), float(size[1])
        w, x, y, z = quat_wxyz
        # the capsule's local +z axis in the parent frame (third column of R(quat))
        axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        return rr.Capsules3D(
            lengths=[2 * h],
            radii=[r],
            translations=[pos - h * axis],
            quaternions=[q],
            colors=[color],
        )
    if gtype == g.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2 * float(size[1])],
            radii=[float(size[0])],
            centers=[pos],
            quaternions=[q],
            colors=[color],
            fill_mode="solid",
        )
    if gtype == g.mjGEOM_BOX:
        return rr.Boxes3D(
            half_sizes=[size[:3]],
            centers=[pos],
            quaternions=[q],
            colors=[color],
            fill_mode="solid",
        )
    return None


def body_paths(model: mujoco.MjModel, bodies: Sequence[int]) -> dict[int, str]:
    """Entity paths ``world/<name split at '/'>`` of bodies; flat names if one would nest."""
    names = {b: model.body(b).name or f"body{b}" for b in bodies}
    nested = {b: "/".join(part(p) for p in n.split("/")) for b, n in names.items()}
    values = list(nested.values())
    clash = any(a != b and b.startswith(a + "/") for a in values for b in values)
    if clash:
        nested = {b: part(n) for b, n in names.items()}
    return {b: f"world/{p}" for b, p in nested.items()}


def arm_base(model: mujoco.MjModel) -> np.ndarray:
    """Position [m] (3,) of the arm's base: the top body (a child of the world) of the
    first body that moves; the world origin for a model without moving bodies."""
    moving = [b for b in range(1, model.nbody) if model.body_weldid[b] != 0]
    if not moving:
        return np.zeros(3)
    return np.array(model.body_pos[int(model.body_rootid[moving[0]])], dtype=float)


class SceneGeometry:
    """Bodies and geoms of a model as logged: paths, which bodies move, which geoms collide.

    ``moving_alpha`` (0-1, None: as in the model) sets the opacity of the moving bodies'
    geoms (the arm), so that what the arm's wrist would hide stays visible through it.
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, moving_alpha: float | None = None
    ) -> None:
        import mujoco

        self.model = model
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = data.qpos
        mujoco.mj_kinematics(model, scratch)
        self._xpos = scratch.xpos.copy()
        self._xquat = scratch.xquat.copy()
        bodies = sorted({int(b) for b in model.geom_bodyid if b != 0})
        self.body_path = body_paths(model, bodies)
        self.body_path[0] = "world/scene"
        self.moving = np.array([b for b in bodies if model.body_weldid[b] != 0], dtype=np.intp)
        self.static_bodies = [b for b in bodies if model.body_weldid[b] == 0]
        self.geoms: list[tuple[str, Any]] = []
        self.collision_paths: list[str] = []
        self.visual_paths: list[str] = []
        used: set[str] = set()
        lows: list[float] = []  # bottoms of the world's geoms (the table legs)
        for g in range(model.ngeom):
            b = int(model.geom_bodyid[g])
            rgba = model.geom_rgba[g].copy()
            if model.geom_matid[g] >= 0:
                rgba = model.mat_rgba[model.geom_matid[g]].copy()
            if rgba[3] == 0:
                continue
            if moving_alpha is not None and b != 0 and model.body_weldid[b] != 0:
                rgba[3] = min(float(rgba[3]), float(moving_alpha))
            arche = geom_archetype(
                int(model.geom_type[g]),
                model.geom_size[g],
                model.geom_pos[g],
                model.geom_quat[g],
                rgba,
            )
            if arche is None:
                continue
            if b == 0:
                half = (
                    float(model.geom_size[g][2])
                    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
                    else float(model.geom_rbound[g])
                )
                lows.append(float(scratch.geom_xpos[g][2]) - half)
            collides = model.geom_contype[g] != 0 or model.geom_conaffinity[g] != 0
            name = model.geom(g).name.split("/")[-1]
            if not name or name.startswith("unnamed_"):  # dm_control names unnamed geoms
                name = f"{'collision' if collides else 'visual'}{g}"
            path = f"{self.body_path[b]}/{part(name)}"
            if path in used:
                path = f"{path}_{g}"
            used.add(path)
            self.geoms.append((path, arche))
            if b != 0:
                (self.collision_paths if collides else self.visual_paths).append(path)
        self.sites: list[tuple[str, np.ndarray]] = [
            (model.site(s).name or f"site{s}", np.array(model.site_pos[s], dtype=float))
            for s in range(model.nsite)
            if model.site_bodyid[s] == 0
        ]
        """Names and positions [m] (3,) of the target sites (the world's sites)."""
        self.base: np.ndarray = arm_base(model)
        """Position [m] (3,) of the arm's base (:func:`arm_base`)."""
        self.floor_z: float | None = min(lows) if lows else None
        """Lowest point of the world's geoms [m] (the floor under the table), or None."""
        # only hide collision geoms of bodies drawn with visual geoms as well
        bodies_with_visual = {p.rsplit("/", 1)[0] for p in self.visual_paths}
        self.collision_paths = [
            p for p in self.collision_paths if p.rsplit("/", 1)[0] in bodies_with_visual
        ]

    def log_static(self, rec: rr.RecordingStream, site_labels: Sequence[str | None] = ()) -> None:
        """Log the geoms, the static body transforms and the target sites, labelled with
        ``site_labels`` (one text or None per site of :attr:`sites`; default their names)."""
        import rerun as rr

        for path, arche in self.geoms:
            rec.log(path, arche, static=True)
        for b in self.static_bodies:
            rec.log(
                self.body_path[b],
                rr.Transform3D(translation=self._xpos[b], quaternion=quat_xyzw(self._xquat[b])),
                static=True,
            )
        model = self.model
        world_sites = [s for s in range(model.nsite) if model.site_bodyid[s] == 0]
        labels = list(site_labels) or [name for name, _ in self.sites]
        for s, (name, pos), label in zip(world_sites, self.sites, labels, strict=True):
            r = float(model.site_size[s][0])
            color = (np.clip(model.site_rgba[s], 0, 1) * 255).round().astype(np.uint8)
            rec.log(
                f"world/targets/{part(name)}",
                rr.Ellipsoids3D(
                    half_sizes=[[r, r, r]],
                    centers=[pos],
                    colors=[color],
                    labels=None if label is None else [label],
                    fill_mode="solid",
                ),
                static=True,
            )


LABEL_GAP = 0.01
"""Labels closer than this [m] to one already drawn are left out (one label per place)."""


def near(p: np.ndarray, labelled: Sequence[np.ndarray], gap: float = LABEL_GAP) -> bool:
    """True when point ``p`` (3,) [m] lies within ``gap`` of one of ``labelled``."""
    return any(float(np.linalg.norm(np.asarray(p) - q)) < gap for q in labelled)


class Labels:
    """The labels of a task recording's 3-D scene: each text once and each place once.

    :meth:`claim` hands out a text for an entity's point; a text already given to another
    entity, or a place (within :data:`LABEL_GAP`) that already carries a label, gets None
    (the point is drawn unlabelled). The entity that holds a text gets it again, so an
    entity re-logged with its label (the attractor after each learning update) keeps it.
    """

    def __init__(self, gap: float = LABEL_GAP) -> None:
        self.gap = float(gap)
        self.placed: dict[str, tuple[str, np.ndarray]] = {}
        """Each handed-out text: the entity holding it and where [m] (3,)."""

    def claim(self, text: str, pos: np.ndarray, entity: str) -> str | None:
        """``text`` if ``entity``'s point ``pos`` (3,) [m] may carry it, else None."""
        p = np.asarray(pos, dtype=float).reshape(3)
        if text in self.placed:
            return text if self.placed[text][0] == entity else None
        if near(p, self.places, self.gap):
            return None
        self.placed[text] = (entity, p)
        return text

    @property
    def places(self) -> list[np.ndarray]:
        """The labelled places [m] (3,)."""
        return [pos for _, pos in self.placed.values()]


def task_points(info: dict[str, Any]) -> dict[str, np.ndarray]:
    """The single points (3,) [m] of ``info`` and ``info['geometry']`` by key (e.g.
    ``target``, ``spot``, ``train_start_center``); the geometry's win on a shared key."""
    out: dict[str, np.ndarray] = {}
    sources = [info, info.get("geometry")]
    for src in sources:
        if not isinstance(src, dict):
            continue
        for key, value in src.items():
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                continue
            if arr.shape == (3,) and np.all(np.isfinite(arr)):
                out[str(key)] = arr
    return out


def site_labels(
    sites: Sequence[tuple[str, np.ndarray]], points: dict[str, np.ndarray]
) -> list[str]:
    """The label of each target site (name, position (3,) [m]): its name, unless the task
    names another place so (polish-v2's site ``spot`` is the end-effector target at the
    attractor, its geometry's ``spot`` the surface point under it). Such a site takes the
    task's name of its own place (``target``), else ``<name> site``."""
    out = []
    for name, pos in sites:
        if name in points and not near(points[name], [pos]):
            here = [k for k, p in points.items() if k != name and near(p, [pos])]
            name = here[0] if here else f"{name} site"
        out.append(name)
    return out


def log_scene(rec: rr.RecordingStream, geometry: SceneGeometry, info: dict[str, Any]) -> Labels:
    """Log the scene (:meth:`SceneGeometry.log_static`) and the task geometry
    (:func:`log_task_geometry`) with one label per text and per place; returns the
    :class:`Labels` handed out, for the labels logged later (the attractor)."""
    labels = Labels()
    names = site_labels(geometry.sites, task_points(info))
    claimed = [
        labels.claim(label, pos, f"world/targets/{part(name)}")
        for label, (name, pos) in zip(names, geometry.sites, strict=True)
    ]
    geometry.log_static(rec, claimed)
    log_task_geometry(rec, info, labels)
    return labels


START_COLOR = (205, 205, 210, 255)
"""Colour of the task's start markers (training start, evaluation starts)."""
PATH_SET_COLOR = (70, 215, 150, 255)
"""Colour of a task's reference paths (polish: the pattern; lasa-arm: the demonstrations),
apart from the end effector's path (blue, orange), the locality boundary (violet) and the
field (coolwarm)."""
_POINT_SETS = ("starts", "points")
"""Keys ending so name sets of separate points (N, 3), drawn as points, not as a strip."""


def log_task_geometry(
    rec: rr.RecordingStream, info: dict[str, Any], labels: Labels | None = None
) -> None:
    """Point sets in ``info`` (top level and ``info['geometry']``) as task geometry.

    ``region`` ([lo, hi]) becomes a wireframe box; a point (3,) a point (a small grey
    one, unlabelled, if its key names a start); a list of points (N, 3) a line strip
    (points if its key ends in ``starts`` or ``points``); a
    list of such lists (M, N, 3) M strips. Other values (obstacles, surface) are skipped:
    the scene's geoms show them. A point is labelled with its key if ``labels`` (default:
    a fresh :class:`Labels`) hands the key out for its place.
    """
    labels = Labels() if labels is None else labels
    import rerun as rr

    sources = [info]
    if isinstance(info.get("geometry"), dict):
        sources.append(info["geometry"])
    for src in sources:
        for key, value in src.items():
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                continue
            if not np.all(np.isfinite(arr)):
                continue
            path = f"world/task/{part(key)}"
            if key == "region" and arr.shape == (2, 3):
                lo, hi = np.minimum(arr[0], arr[1]), np.maximum(arr[0], arr[1])
                arche: Any = rr.Boxes3D(
                    mins=[lo],
                    sizes=[hi - lo],
                    colors=[(120, 120, 120, 255)],
                    radii=0.001,
                    labels=[key],
                    show_labels=False,
                )
            elif arr.shape == (3,) and "start" in key:  # a start marker, like the starts
                arche = rr.Points3D([arr], radii=0.004, colors=[START_COLOR])
            elif arr.shape == (3,):
                text = labels.claim(key, arr, path)
                arche = rr.Points3D([arr], radii=0.01, labels=None if text is None else [text])
            elif arr.ndim == 2 and arr.shape[1] == 3 and key.endswith(_POINT_SETS):
                arche = rr.Points3D(arr, radii=0.004, colors=[START_COLOR])
            elif arr.ndim == 2 and arr.shape[1] == 3 and len(arr) >= 2:
                arche = rr.LineStrips3D(
                    [arr], radii=0.002, colors=[PATH_SET_COLOR], labels=[key], show_labels=False
                )
            elif arr.ndim == 3 and arr.shape[2] == 3 and arr.shape[1] >= 2:
                arche = rr.LineStrips3D(list(arr), radii=0.0015, colors=[PATH_SET_COLOR])
            else:
                continue
            rec.log(path, arche, static=True)
