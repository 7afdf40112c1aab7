"""Rerun recordings of task runs and of the LASA benchmark, written headless.

:class:`RerunHook` implements :class:`envs.hooks.RunHook`: the task runner calls it and it
writes a ``.rrd`` file that ``rerun file.rrd`` opens on a ready-made layout.
:func:`log_lasa` records the LASA benchmark in 2-D the same way. Neither ever spawns a
viewer; both write to a temporary file next to the target and rename it when done, so
a reader never sees a half-written recording and a failed run leaves none behind.

Entity paths of a task recording (all positions in the world frame, SI units)::

    world                                   view coordinates (right-handed, z up)
    world/scene/<geom>                      static geoms of the world body (table, obstacles,
                                            surface), static
    world/<body path>                       one entity per body with geoms (``arm/link3`` ->
                                            ``world/arm/link3``): Transform3D, static for bodies
                                            welded to the world, else every k-th control step
    world/<body path>/<geom>                the body's capsules, cylinders, boxes, spheres,
                                            ellipsoids in the body frame, static
    world/targets/<site>                    target sites (spheres), static
    world/task/<key>                        task geometry from ``info`` (e.g. a pattern), static
    world/ee                                end-effector point, every k-th step
    world/paths/<phase>/episode_NNNN        end-effector path of an episode, one strip per
                                            stretch, blue where LMDS drove, orange where the
                                            teacher did
    world/interventions/episode_NNNN        the teacher's stretches alone (thick)
    world/field/slice                       outline of the slice the field is drawn on
    world/field/arrows                      DS velocity g(x) on the slice, coloured by kappa
                                            (grey where M = I)
    world/field/streamlines                 a few streamlines of g
    world/field/gp_points/kappa             GP training inputs coloured by their kappa target
    world/field/gp_points/rotation          the same coloured by their rotation angle |theta|
    world/field/locality/boundary           where the distance to the nearest training input
                                            equals ``locality_radius`` on the slice (M = I
                                            outside)
    world/field/locality/spheres            spheres of radius ``locality_radius`` around (up
                                            to ``max_spheres``) training inputs
    world/field/attractor                   the attractor x*
    plots/speed/{commanded,achieved,lmds}   |v| [m/s]
    plots/velocity/{commanded,achieved}     v (x, y, z) [m/s]
    plots/tracking_error                    |achieved - commanded| / |commanded|
    plots/modulation/{kappa,rotation_angle} GP-MDS kappa and |theta| [rad] at the end effector
    plots/teacher_active                    1 while the teacher drives
    plots/points_kept                       GP-MDS training points, at each learning update
    episodes/<metric>                       per episode: success, points_kept, corrections,
                                            tracking_error_mean/max, teacher_fraction and every
                                            other number of the episode summary
    log/teacher                             text log: each intervention (start, end, length)
    log/run                                 text log: run start, episode summaries, run end
    run/info, run/result                    the run's config and result as JSON documents

Timelines: ``sim_time`` (simulation time accumulated over the run's episodes, so episodes
follow each other), ``episode`` and ``step`` (control step index over the run).
"""

from __future__ import annotations

import json
import math
import os
import re
import uuid
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import mujoco
    import rerun as rr

    from envs.hooks import StepRecord
    from lmds.gpmds import GPMDS
    from lmds.lasa_benchmark import LasaSettings

__all__ = ["RerunHook", "log_lasa"]

APPLICATION_ID = "lmds-bench"
"""The rerun application id of every recording (one blueprint per application)."""

LMDS_COLOR = (31, 119, 180, 255)
"""Path colour where LMDS drove (RGBA, 0-255)."""
TEACHER_COLOR = (255, 127, 14, 255)
"""Path colour where the teacher drove (RGBA, 0-255)."""
_GREY = (150, 150, 150, 255)
_LOCALITY_COLOR = (148, 103, 189, 255)
_IDENTITY_COLOR = (44, 160, 44, 255)
_KAPPA_RANGE = (-1.0, 1.0)
_ANGLE_RANGE = (0.0, 0.5 * math.pi)  # [rad]; larger angles get the top colour


# ---------------------------------------------------------------------------- files
def _discard(rec: rr.RecordingStream, tmp: Path) -> None:
    try:
        rec.disconnect()
    finally:
        if tmp.exists():
            tmp.unlink()


class _AtomicRecording:
    """A recording stream saved to a temporary file, renamed onto ``path`` by :meth:`commit`.

    If the object is dropped (or the interpreter exits) before :meth:`commit`, the
    temporary file is deleted.
    """

    def __init__(self, path: str | os.PathLike[str], name: str) -> None:
        import rerun as rr

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = self.path.parent / f".{self.path.name}.{uuid.uuid4().hex[:12]}.tmp"
        self.rec = rr.RecordingStream(APPLICATION_ID, make_default=False, make_thread_default=False)
        self.rec.set_log_time_enabled(False)
        self.rec.save(self.tmp)
        self.rec.send_recording_name(name)
        self._finalizer = weakref.finalize(self, _discard, self.rec, self.tmp)

    def commit(self) -> Path:
        """Flush, close the file and rename it onto the target path."""
        if not self._finalizer.alive:
            raise RuntimeError(f"recording {self.path} was already closed")
        self._finalizer.detach()
        try:
            self.rec.flush()
            self.rec.disconnect()
            os.replace(self.tmp, self.path)
        except BaseException:
            if self.tmp.exists():
                self.tmp.unlink()
            raise
        return self.path

    def discard(self) -> None:
        """Close the file and delete it (the target path is left untouched)."""
        self._finalizer()

    @property
    def open(self) -> bool:
        """True until :meth:`commit` or :meth:`discard`."""
        return self._finalizer.alive


# ---------------------------------------------------------------------------- helpers
_PART = re.compile(r"[^A-Za-z0-9_\-.]")


def _part(name: str) -> str:
    """One entity-path part made of characters rerun accepts unescaped."""
    out = _PART.sub("_", name)
    return out or "_"


def _colors(values: np.ndarray, vmin: float, vmax: float, cmap: str) -> np.ndarray:
    """RGBA colours, shape (N, 4) uint8, of ``values`` (N,) through a matplotlib colormap."""
    import matplotlib

    t = np.clip((np.asarray(values, dtype=float) - vmin) / (vmax - vmin), 0.0, 1.0)
    return (matplotlib.colormaps[cmap](t) * 255).round().astype(np.uint8)


def _kappa_colors(kappa: np.ndarray) -> np.ndarray:
    return _colors(kappa, *_KAPPA_RANGE, "coolwarm")


def _angle_colors(angle: np.ndarray) -> np.ndarray:
    return _colors(angle, *_ANGLE_RANGE, "viridis")


def _quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternions, shape (..., 4), to rerun's (x, y, z, w)."""
    return np.ascontiguousarray(np.asarray(wxyz)[..., [1, 2, 3, 0]], dtype=np.float32)


def _json_text(obj: Any) -> str:
    return json.dumps(obj, indent=2, default=str, allow_nan=True)


def _numeric_items(summary: dict[str, Any]) -> dict[str, float]:
    """The finite numbers (bools as 0/1) of a summary dict, one level of nesting joined by '.'."""
    out: dict[str, float] = {}
    for key, value in summary.items():
        if isinstance(value, dict):
            for k2, v2 in value.items():
                if isinstance(v2, (bool, int, float, np.integer, np.floating)):
                    out[f"{key}.{k2}"] = float(v2)
        elif isinstance(value, (bool, int, float, np.integer, np.floating)):
            out[key] = float(value)
    return {k: v for k, v in out.items() if math.isfinite(v)}


def _rotation_angle(theta: np.ndarray) -> np.ndarray:
    """|theta| per row, shape (N,), of rotation parameters theta (N, p) [rad]."""
    return np.linalg.norm(np.atleast_2d(theta), axis=1)


def _streamlines(
    model: GPMDS, seeds: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, steps: int = 400
) -> list[np.ndarray]:
    """Streamlines of ``model.velocity_batch`` from ``seeds`` (S, d), in arc-length steps.

    A line stops at the attractor, where the field vanishes, or when it leaves the box
    ``[lo, hi]`` grown by 10 %. Returns lines of shape (K, d), K >= 2.
    """
    diag = float(np.linalg.norm(hi - lo))
    ds = diag / 150.0
    pad = 0.1 * (hi - lo) + 1e-9
    box_lo, box_hi = lo - pad, hi + pad
    x = np.array(seeds, dtype=float)
    paths = [[p.copy()] for p in x]
    active = np.ones(len(x), dtype=bool)
    target = np.asarray(model.attractor, dtype=float)
    for _ in range(steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        v = model.velocity_batch(x[idx])
        speed = np.linalg.norm(v, axis=1)
        moving = speed > 1e-12
        step = np.zeros_like(v)
        step[moving] = v[moving] * (ds / speed[moving, None])
        x[idx] += step
        for j, i in enumerate(idx):
            if not moving[j]:
                active[i] = False
                continue
            paths[i].append(x[i].copy())
            if np.linalg.norm(x[i] - target) < ds or np.any(x[i] < box_lo) or np.any(x[i] > box_hi):
                active[i] = False
    return [np.array(p) for p in paths if len(p) >= 2]


def _boundary_lines(
    model: GPMDS, gx: np.ndarray, gy: np.ndarray, to_points: Any
) -> list[np.ndarray]:
    """Contour lines (in grid coordinates (K, 2)) where the distance to the nearest
    training input equals ``model.locality_radius``; ``to_points`` maps (M, 2) grid
    coordinates to model-space points (M, d)."""
    if model.n_points == 0:
        return []
    import contourpy
    from scipy.spatial import cKDTree

    GX, GY = np.meshgrid(gx, gy)
    flat = np.stack([GX.ravel(), GY.ravel()], axis=1)
    dmin, _ = cKDTree(model.X).query(to_points(flat))
    gen = contourpy.contour_generator(GX, GY, dmin.reshape(GX.shape))
    return [np.asarray(line) for line in gen.lines(model.locality_radius) if len(line) >= 2]


def _circle(center: np.ndarray, radius: float, n: int = 64) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n)
    return np.asarray(center)[None, :2] + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


# ---------------------------------------------------------------------------- geometry
def _geom_archetype(
    gtype: int, size: np.ndarray, pos: np.ndarray, quat_wxyz: np.ndarray, rgba: np.ndarray
) -> Any | None:
    """The rerun archetype of one MuJoCo geom in its parent frame, or None (plane, mesh...)."""
    import mujoco
    import rerun as rr

    q = _quat_xyzw(quat_wxyz)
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


def _body_paths(model: mujoco.MjModel, bodies: Sequence[int]) -> dict[int, str]:
    """Entity paths ``world/<name split at '/'>`` of bodies; flat names if one would nest."""
    names = {b: model.body(b).name or f"body{b}" for b in bodies}
    nested = {b: "/".join(_part(p) for p in n.split("/")) for b, n in names.items()}
    values = list(nested.values())
    clash = any(a != b and b.startswith(a + "/") for a in values for b in values)
    if clash:
        nested = {b: _part(n) for b, n in names.items()}
    return {b: f"world/{p}" for b, p in nested.items()}


class _Geometry:
    """Bodies and geoms of a model as logged: paths, which bodies move, which geoms collide."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        import mujoco

        self.model = model
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = data.qpos
        mujoco.mj_kinematics(model, scratch)
        self._xpos = scratch.xpos.copy()
        self._xquat = scratch.xquat.copy()
        bodies = sorted({int(b) for b in model.geom_bodyid if b != 0})
        self.body_path = _body_paths(model, bodies)
        self.body_path[0] = "world/scene"
        self.moving = np.array([b for b in bodies if model.body_weldid[b] != 0], dtype=np.intp)
        self.static_bodies = [b for b in bodies if model.body_weldid[b] == 0]
        self.geoms: list[tuple[str, Any]] = []
        self.collision_paths: list[str] = []
        self.visual_paths: list[str] = []
        used: set[str] = set()
        for g in range(model.ngeom):
            b = int(model.geom_bodyid[g])
            rgba = model.geom_rgba[g].copy()
            if model.geom_matid[g] >= 0:
                rgba = model.mat_rgba[model.geom_matid[g]].copy()
            if rgba[3] == 0:
                continue
            arche = _geom_archetype(
                int(model.geom_type[g]),
                model.geom_size[g],
                model.geom_pos[g],
                model.geom_quat[g],
                rgba,
            )
            if arche is None:
                continue
            collides = model.geom_contype[g] != 0 or model.geom_conaffinity[g] != 0
            name = model.geom(g).name.split("/")[-1]
            if not name or name.startswith("unnamed_"):  # dm_control names unnamed geoms
                name = f"{'collision' if collides else 'visual'}{g}"
            path = f"{self.body_path[b]}/{_part(name)}"
            if path in used:
                path = f"{path}_{g}"
            used.add(path)
            self.geoms.append((path, arche))
            if b != 0:
                (self.collision_paths if collides else self.visual_paths).append(path)
        # only hide collision geoms of bodies drawn with visual geoms as well
        bodies_with_visual = {p.rsplit("/", 1)[0] for p in self.visual_paths}
        self.collision_paths = [
            p for p in self.collision_paths if p.rsplit("/", 1)[0] in bodies_with_visual
        ]

    def log_static(self, rec: rr.RecordingStream) -> None:
        import rerun as rr

        for path, arche in self.geoms:
            rec.log(path, arche, static=True)
        for b in self.static_bodies:
            rec.log(
                self.body_path[b],
                rr.Transform3D(translation=self._xpos[b], quaternion=_quat_xyzw(self._xquat[b])),
                static=True,
            )
        model = self.model
        for s in range(model.nsite):
            if model.site_bodyid[s] != 0:
                continue
            name = model.site(s).name or f"site{s}"
            r = float(model.site_size[s][0])
            color = (np.clip(model.site_rgba[s], 0, 1) * 255).round().astype(np.uint8)
            rec.log(
                f"world/targets/{_part(name)}",
                rr.Ellipsoids3D(
                    half_sizes=[[r, r, r]],
                    centers=[model.site_pos[s]],
                    colors=[color],
                    labels=[name],
                    fill_mode="solid",
                ),
                static=True,
            )


# ---------------------------------------------------------------------------- buffer
class _StepBuffer:
    """Preallocated columns of the logged control steps, sent with ``send_columns``."""

    def __init__(self, capacity: int, n_bodies: int) -> None:
        self.capacity = capacity
        self.n = 0
        self.t = np.empty(capacity)
        self.episode = np.empty(capacity, dtype=np.int64)
        self.step = np.empty(capacity, dtype=np.int64)
        self.ee = np.empty((capacity, 3))
        self.v = np.empty((capacity, 3))
        self.cmd = np.empty((capacity, 3))
        self.lmds = np.empty((capacity, 3))
        self.err = np.empty(capacity)
        self.kappa = np.empty(capacity)
        self.angle = np.empty(capacity)
        self.teacher = np.empty(capacity)
        self.pos = np.empty((capacity, n_bodies, 3))
        self.quat = np.empty((capacity, n_bodies, 4))


# ---------------------------------------------------------------------------- the hook
class RerunHook:
    """A :class:`envs.hooks.RunHook` that writes a rerun recording of a task run.

    Every method of the protocol logs what it receives; :meth:`run_end` (or :meth:`close`)
    writes the file. Use it as a context manager, or call :meth:`abort` on failure, to
    delete the temporary file right away; otherwise it is deleted when the hook is
    garbage-collected or the interpreter exits.

    Args:
        path: target ``.rrd`` file; its folder is created if needed.
        every: log the arm's transforms and the time series every ``every``-th control
            step (positive). Teacher take-overs and releases are logged at the exact step.
        field_grid: arrows per side of the square grid on the field slice (>= 2).
        streamlines: number of streamlines drawn after each learning update (>= 0).
        max_spheres: at most this many locality spheres (evenly sub-sampled inputs).
        slice_axis: axis (0, 1, 2) normal to the field slice; None picks the thinnest
            axis of the task region (z on ties). The slice passes through the median
            training input along that axis (clipped into the region), else its centre.
        flush_rows: logged steps buffered before they are sent to the file.

    Raises:
        ValueError: an argument is out of range.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        every: int = 10,
        field_grid: int = 15,
        streamlines: int = 8,
        max_spheres: int = 64,
        slice_axis: int | None = None,
        flush_rows: int = 2048,
    ) -> None:
        if int(every) < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        if int(field_grid) < 2:
            raise ValueError(f"field_grid must be >= 2, got {field_grid}")
        if int(streamlines) < 0 or int(max_spheres) < 0:
            raise ValueError("streamlines and max_spheres must be >= 0")
        if slice_axis is not None and slice_axis not in (0, 1, 2):
            raise ValueError(f"slice_axis must be 0, 1, 2 or None, got {slice_axis}")
        if int(flush_rows) < 1:
            raise ValueError(f"flush_rows must be >= 1, got {flush_rows}")
        self.path = Path(path)
        self.every = int(every)
        self.field_grid = int(field_grid)
        self.streamlines = int(streamlines)
        self.max_spheres = int(max_spheres)
        self.slice_axis = slice_axis
        self.flush_rows = int(flush_rows)
        self._file: _AtomicRecording | None = None
        self._geometry: _Geometry | None = None
        self._buf: _StepBuffer | None = None
        self._t_offset = 0.0
        self._t_last = 0.0
        self._global_step = 0
        self._episode = 0
        self._phase = "train"
        self._reset_episode()

    # ------------------------------------------------------------------ lifecycle
    @property
    def rec(self) -> rr.RecordingStream:
        """The recording stream (after :meth:`run_start`)."""
        if self._file is None or not self._file.open:
            raise RuntimeError("RerunHook: run_start() has not been called or the file is closed")
        return self._file.rec

    def close(self) -> Path:
        """Write the pending data and rename the file onto :attr:`path`; returns the path."""
        if self._file is None:
            raise RuntimeError("RerunHook.close(): nothing recorded (run_start was not called)")
        if self._buf is not None:
            self._flush()
        return self._file.commit()

    def abort(self) -> None:
        """Drop the recording: close and delete the temporary file (no-op when closed)."""
        if self._file is not None:
            self._file.discard()

    def __enter__(self) -> RerunHook:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._file is None or not self._file.open:
            return
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def _set_time(self, t: float | None = None) -> None:
        rec = self.rec
        rec.set_time("sim_time", duration=self._t_last if t is None else t)
        rec.set_time("episode", sequence=self._episode)
        rec.set_time("step", sequence=self._global_step)

    def _reset_episode(self) -> None:
        self._step_in_episode = 0
        self._teacher_prev = False
        self._teacher_since = 0.0
        self._teacher_from: np.ndarray | None = None
        self._n_teacher_steps = 0
        self._err_sum = 0.0
        self._err_max = 0.0
        self._n_err = 0
        self._path: list[np.ndarray] = []
        self._path_teacher: list[bool] = []

    # ------------------------------------------------------------------ RunHook
    def run_start(
        self, task: str, arm: str, model: mujoco.MjModel, data: mujoco.MjData, info: dict[str, Any]
    ) -> None:
        """Open the file; log the scene's geometry, the task geometry and the blueprint."""
        import rerun as rr

        if self._file is not None:
            raise RuntimeError("RerunHook.run_start() called twice; use one hook per run")
        self._file = _AtomicRecording(self.path, f"{task} / {arm}")
        rec = self.rec
        geometry = _Geometry(model, data)
        self._geometry = geometry
        self._buf = _StepBuffer(self.flush_rows, len(geometry.moving))
        rec.send_blueprint(self._blueprint(geometry), make_active=True, make_default=True)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        geometry.log_static(rec)
        self._log_task_geometry(info)
        rec.log(
            "run/info",
            rr.TextDocument(
                f"# {task} on {arm}\n\n```json\n{_json_text(info)}\n```",
                media_type=rr.MediaType.MARKDOWN,
            ),
            static=True,
        )
        series = {
            "plots/speed/commanded": ("commanded", (214, 39, 40)),
            "plots/speed/achieved": ("achieved", (31, 119, 180)),
            "plots/speed/lmds": ("LMDS", (44, 160, 44)),
            "plots/tracking_error": ("tracking error", (214, 39, 40)),
            "plots/modulation/kappa": ("kappa", (148, 103, 189)),
            "plots/modulation/rotation_angle": ("rotation angle [rad]", (140, 86, 75)),
            "plots/teacher_active": ("teacher active", TEACHER_COLOR[:3]),
            "plots/points_kept": ("points kept", (23, 190, 207)),
        }
        for path, (name, color) in series.items():
            rec.log(path, rr.SeriesLines(names=[name], colors=[color]), static=True)
        for which in ("commanded", "achieved"):
            rec.log(
                f"plots/velocity/{which}",
                rr.SeriesLines(
                    names=[f"{which} {a}" for a in "xyz"],
                    colors=[(214, 39, 40), (44, 160, 44), (31, 119, 180)],
                ),
                static=True,
            )
        self._set_time(0.0)
        rec.log("log/run", rr.TextLog(f"run start: task {task}, arm {arm}"))

    def episode_start(self, episode: int, phase: str, data: mujoco.MjData) -> None:
        """Start an episode: its time starts where the previous one ended."""
        self._episode = int(episode)
        self._phase = str(phase)
        self._t_offset = self._t_last
        self._reset_episode()

    def step(self, record: StepRecord, data: mujoco.MjData) -> None:
        """Keep every ``every``-th step (and every teacher take-over and release)."""
        t = self._t_offset + record.time
        self._t_last = t
        self._global_step += 1
        active = bool(record.teacher_active)
        err = float(record.tracking_error)
        if math.isfinite(err):
            self._err_sum += err
            self._n_err += 1
            if err > self._err_max:
                self._err_max = err
        if active:
            self._n_teacher_steps += 1
        changed = active != self._teacher_prev
        if changed:
            self._teacher_changed(record, active, t)
        k = self._step_in_episode
        self._step_in_episode = k + 1
        if k % self.every and not changed:
            return
        if not changed:
            self._path.append(np.array(record.ee_position, dtype=float))
            self._path_teacher.append(active)
        buf = self._buf
        if buf is None:
            raise RuntimeError("RerunHook.step() before run_start()")
        i = buf.n
        buf.t[i] = t
        buf.episode[i] = self._episode
        buf.step[i] = self._global_step
        buf.ee[i] = record.ee_position
        buf.v[i] = record.ee_velocity
        buf.cmd[i] = record.commanded_velocity
        buf.lmds[i] = record.lmds_velocity
        buf.err[i] = err
        buf.kappa[i] = record.kappa
        buf.angle[i] = record.rotation_angle
        buf.teacher[i] = active
        ids = self._geometry.moving  # type: ignore[union-attr]
        buf.pos[i] = data.xpos[ids]
        buf.quat[i] = data.xquat[ids]
        buf.n = i + 1
        if buf.n == buf.capacity:
            self._flush()

    def _teacher_changed(self, record: StepRecord, active: bool, t: float) -> None:
        import rerun as rr

        pos = np.array(record.ee_position, dtype=float)
        # the stretch boundary belongs to both stretches, so the coloured strips join
        self._path.append(pos)
        self._path_teacher.append(self._teacher_prev)
        self._path.append(pos.copy())
        self._path_teacher.append(active)
        self._teacher_prev = active
        self._set_time(t)
        xyz = ", ".join(f"{c:.3f}" for c in pos)
        if active:
            self._teacher_since = record.time
            self._teacher_from = pos
            self.rec.log(
                "log/teacher",
                rr.TextLog(
                    f"episode {self._episode}: teacher takes over at t = {record.time:.3f} s, "
                    f"x = ({xyz}) m",
                    level=rr.TextLogLevel.WARN,
                ),
            )
        else:
            self.rec.log(
                "log/teacher",
                rr.TextLog(
                    f"episode {self._episode}: teacher releases at t = {record.time:.3f} s, "
                    f"x = ({xyz}) m, after {record.time - self._teacher_since:.3f} s",
                    level=rr.TextLogLevel.INFO,
                ),
            )

    def learning_update(
        self, episode: int, model: GPMDS, region: tuple[np.ndarray, np.ndarray]
    ) -> None:
        """Log the learned field on a slice through ``region``, the GP points and locality."""
        import rerun as rr

        rec = self.rec
        self._set_time()
        rec.log("plots/points_kept", rr.Scalars([float(model.n_points)]))
        if model.dim != 3:
            rec.log(
                "log/run",
                rr.TextLog(
                    f"episode {episode}: field not drawn, the GP-MDS is {model.dim}-D "
                    "(the world is 3-D)",
                    level=rr.TextLogLevel.WARN,
                ),
            )
            return
        lo = np.asarray(region[0], dtype=float).reshape(3)
        hi = np.asarray(region[1], dtype=float).reshape(3)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        ext = hi - lo
        if self.slice_axis is None:
            axis = int(2 - np.argmin(ext[::-1]))  # thinnest axis, z first on ties
        else:
            axis = self.slice_axis
        a, b = [i for i in range(3) if i != axis]
        X = np.asarray(model.X)
        level = float(np.median(X[:, axis])) if len(X) else 0.5 * (lo[axis] + hi[axis])
        level = float(np.clip(level, lo[axis], hi[axis]))
        # the slice: the region's extent in-plane (a small square if degenerate)
        span = max(float(ext[a]), float(ext[b]), 1e-3)
        s_lo, s_hi = lo.copy(), hi.copy()
        for i in (a, b):
            if ext[i] < 1e-6:
                s_lo[i] -= 0.5 * span
                s_hi[i] += 0.5 * span
        s_lo[axis] = s_hi[axis] = level

        def plane(uv: np.ndarray) -> np.ndarray:
            P = np.full((len(uv), 3), level)
            P[:, a] = uv[:, 0]
            P[:, b] = uv[:, 1]
            return P

        n = self.field_grid
        gu = np.linspace(s_lo[a], s_hi[a], n)
        gv = np.linspace(s_lo[b], s_hi[b], n)
        U, V = np.meshgrid(gu, gv)
        P = plane(np.stack([U.ravel(), V.ravel()], axis=1))
        G = model.velocity_batch(P)
        theta, kappa = model.parameters_batch(P)
        spacing = min(gu[1] - gu[0], gv[1] - gv[0])
        speed = np.linalg.norm(G, axis=1)
        scale = 0.9 * spacing / max(float(speed.max()), 1e-12)
        colors = _kappa_colors(kappa)
        identity = (np.abs(kappa) < 1e-12) & (_rotation_angle(theta) < 1e-12)
        colors[identity] = _GREY
        rec.log(
            "world/field/arrows",
            rr.Arrows3D(origins=P, vectors=G * scale, colors=colors, radii=0.06 * spacing),
        )
        corners = plane(
            np.array(
                [
                    [s_lo[a], s_lo[b]],
                    [s_hi[a], s_lo[b]],
                    [s_hi[a], s_hi[b]],
                    [s_lo[a], s_hi[b]],
                    [s_lo[a], s_lo[b]],
                ]
            )
        )
        rec.log("world/field/slice", rr.LineStrips3D([corners], colors=[_GREY], radii=0.001))
        if self.streamlines:
            m = self.streamlines
            perim = np.linspace(0.0, 4.0, m, endpoint=False) + 0.5 / m
            inset = 0.05
            ua = s_lo[a] + (s_hi[a] - s_lo[a]) * np.array(
                [inset + (1 - 2 * inset) * _edge(p, 0) for p in perim]
            )
            vb = s_lo[b] + (s_hi[b] - s_lo[b]) * np.array(
                [inset + (1 - 2 * inset) * _edge(p, 1) for p in perim]
            )
            seeds = plane(np.stack([ua, vb], axis=1))
            box_lo = np.minimum(lo, s_lo)
            box_hi = np.maximum(hi, s_hi)
            lines = _streamlines(model, seeds, box_lo, box_hi)
            rec.log(
                "world/field/streamlines",
                rr.LineStrips3D(lines, colors=[(60, 60, 60, 255)], radii=0.0015)
                if lines
                else rr.Clear(recursive=False),
            )
        targets = np.asarray(model.targets)
        p = targets.shape[1] - 1 if targets.ndim == 2 else 0
        if len(X):
            kap = targets[:, p]
            ang = _rotation_angle(targets[:, :p])
            r = 0.004
            rec.log(
                "world/field/gp_points/kappa",
                rr.Points3D(X, colors=_kappa_colors(kap), radii=r),
            )
            rec.log(
                "world/field/gp_points/rotation",
                rr.Points3D(X, colors=_angle_colors(ang), radii=r),
            )
            c = float(model.locality_radius)
            pick = X[np.linspace(0, len(X) - 1, min(len(X), self.max_spheres)).round().astype(int)]
            if self.max_spheres:
                rec.log(
                    "world/field/locality/spheres",
                    rr.Ellipsoids3D(
                        centers=pick,
                        half_sizes=np.full((len(pick), 3), c),
                        colors=[(*_LOCALITY_COLOR[:3], 40)],
                        fill_mode="majorwireframe",
                        line_radii=0.0005,
                    ),
                )
            gu2 = np.linspace(s_lo[a], s_hi[a], 64)
            gv2 = np.linspace(s_lo[b], s_hi[b], 64)
            lines = [plane(line) for line in _boundary_lines(model, gu2, gv2, plane)]
            rec.log(
                "world/field/locality/boundary",
                rr.LineStrips3D(lines, colors=[_LOCALITY_COLOR], radii=0.0015)
                if lines
                else rr.Clear(recursive=False),
            )
        rec.log(
            "world/field/attractor",
            rr.Points3D([model.attractor], colors=[(0, 0, 0, 255)], radii=0.008, labels=["x*"]),
        )

    def episode_end(self, episode: int, phase: str, summary: dict[str, Any]) -> None:
        """Log the episode's path, its interventions and its summary numbers."""
        import rerun as rr

        self._flush()
        rec = self.rec
        self._set_time()
        ep = int(episode)
        if self._path:
            pts = np.array(self._path)
            who = np.array(self._path_teacher)
            cut = np.flatnonzero(np.diff(who.astype(np.int8))) + 1
            strips, colors, teacher_strips = [], [], []
            for seg, flag in zip(np.split(pts, cut), np.split(who, cut), strict=True):
                if len(seg) < 2:
                    continue
                strips.append(seg)
                colors.append(TEACHER_COLOR if flag[0] else LMDS_COLOR)
                if flag[0]:
                    teacher_strips.append(seg)
            if strips:
                rec.log(
                    f"world/paths/{_part(str(phase))}/episode_{ep:04d}",
                    rr.LineStrips3D(strips, colors=colors, radii=0.002),
                )
            if teacher_strips:
                rec.log(
                    f"world/interventions/episode_{ep:04d}",
                    rr.LineStrips3D(teacher_strips, colors=[TEACHER_COLOR], radii=0.005),
                )
        numbers = {
            k: v for k, v in _numeric_items(summary).items() if k not in ("episode", "phase")
        }
        n_steps = max(self._step_in_episode, 1)
        numbers.setdefault("teacher_fraction", self._n_teacher_steps / n_steps)
        if self._n_err:
            numbers.setdefault("tracking_error_mean", self._err_sum / self._n_err)
            numbers.setdefault("tracking_error_max", self._err_max)
        for key, value in numbers.items():
            rec.log(f"episodes/{_part(key)}", rr.Scalars([value]))
        ok = summary.get("success")
        verdict = "success" if ok else ("failure" if ok is not None else "done")
        rec.log(
            "log/run",
            rr.TextLog(
                f"episode {ep} ({phase}): {verdict}; " + json.dumps(summary, default=str),
                level=rr.TextLogLevel.INFO if ok or ok is None else rr.TextLogLevel.WARN,
            ),
        )

    def run_end(self, result: dict[str, Any]) -> None:
        """Log the result document and write the file."""
        import rerun as rr

        rec = self.rec
        self._flush()
        self._set_time()
        rec.log(
            "run/result",
            rr.TextDocument(
                f"```json\n{_json_text(result)}\n```", media_type=rr.MediaType.MARKDOWN
            ),
            static=True,
        )
        rec.log(
            "log/run",
            rr.TextLog(
                f"run end: success {result.get('success')}, "
                f"episodes to success {result.get('episodes_to_success')}"
            ),
        )
        self.close()

    # ------------------------------------------------------------------ internals
    def _flush(self) -> None:
        import rerun as rr

        buf = self._buf
        if buf is None or buf.n == 0:
            return
        rec = self.rec
        n = buf.n
        index = [
            rr.TimeColumn("sim_time", duration=buf.t[:n]),
            rr.TimeColumn("episode", sequence=buf.episode[:n]),
            rr.TimeColumn("step", sequence=buf.step[:n]),
        ]
        geometry = self._geometry
        assert geometry is not None
        quat = _quat_xyzw(buf.quat[:n])
        for j, body in enumerate(geometry.moving):
            rec.send_columns(
                geometry.body_path[int(body)],
                indexes=index,
                columns=rr.Transform3D.columns(translation=buf.pos[:n, j], quaternion=quat[:, j]),
            )
        rec.send_columns(
            "world/ee",
            indexes=index,
            columns=rr.Points3D.columns(
                positions=buf.ee[:n],
                colors=np.tile(np.array(LMDS_COLOR, np.uint8), (n, 1)),
                radii=np.full(n, 0.008, np.float32),
            ).partition(np.ones(n, dtype=np.int64)),
        )
        scalars = {
            "plots/speed/commanded": np.linalg.norm(buf.cmd[:n], axis=1),
            "plots/speed/achieved": np.linalg.norm(buf.v[:n], axis=1),
            "plots/speed/lmds": np.linalg.norm(buf.lmds[:n], axis=1),
            "plots/velocity/commanded": buf.cmd[:n],
            "plots/velocity/achieved": buf.v[:n],
            "plots/tracking_error": buf.err[:n],
            "plots/modulation/kappa": buf.kappa[:n],
            "plots/modulation/rotation_angle": buf.angle[:n],
            "plots/teacher_active": buf.teacher[:n],
        }
        for path, values in scalars.items():
            rec.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=values))
        buf.n = 0

    def _log_task_geometry(self, info: dict[str, Any]) -> None:
        """Point sets in ``info`` (top level and ``info['geometry']``) as task geometry.

        ``region`` ([lo, hi]) becomes a wireframe box; a point (3,) a point; a list of
        points (N, 3) a line strip; a list of such lists (M, N, 3) M strips. Other values
        (obstacles, surface) are skipped: the scene's geoms show them.
        """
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
                path = f"world/task/{_part(key)}"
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
                elif arr.shape == (3,):
                    arche = rr.Points3D([arr], radii=0.01, labels=[key])
                elif arr.ndim == 2 and arr.shape[1] == 3 and len(arr) >= 2:
                    arche = rr.LineStrips3D([arr], radii=0.002, labels=[key])
                elif arr.ndim == 3 and arr.shape[2] == 3 and arr.shape[1] >= 2:
                    arche = rr.LineStrips3D(list(arr), radii=0.0015)
                else:
                    continue
                self.rec.log(path, arche, static=True)

    def _blueprint(self, geometry: _Geometry) -> Any:
        import rerun.blueprint as rrb

        hide_collision = [f"- {p}" for p in geometry.collision_paths]
        hide_visual = [f"- {p}" for p in geometry.visual_paths]
        scene = ["+ world/**", *hide_collision, "- world/field/locality/spheres"]
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Tabs(
                    rrb.Spatial3DView(
                        name="scene, GP points by kappa",
                        origin="world",
                        contents=[*scene, "- world/field/gp_points/rotation"],
                    ),
                    rrb.Spatial3DView(
                        name="scene, GP points by rotation angle",
                        origin="world",
                        contents=[*scene, "- world/field/gp_points/kappa"],
                    ),
                    rrb.Spatial3DView(
                        name="collision geometry, locality spheres",
                        origin="world",
                        contents=["+ world/**", *hide_visual, "- world/field/gp_points/rotation"],
                    ),
                ),
                rrb.Vertical(
                    rrb.Tabs(
                        rrb.TimeSeriesView(name="speed [m/s]", origin="plots/speed"),
                        rrb.TimeSeriesView(name="velocity [m/s]", origin="plots/velocity"),
                        rrb.TimeSeriesView(name="tracking error", origin="plots/tracking_error"),
                        rrb.TimeSeriesView(name="kappa, angle [rad]", origin="plots/modulation"),
                        rrb.TimeSeriesView(name="teacher", origin="plots/teacher_active"),
                        rrb.TimeSeriesView(name="points kept", origin="plots/points_kept"),
                    ),
                    rrb.TimeSeriesView(name="per episode", origin="episodes"),
                    rrb.TextLogView(name="log", origin="log"),
                    row_shares=[3, 2, 2],
                ),
                column_shares=[3, 2],
            ),
            rrb.TimePanel(timeline="sim_time"),
        )


def _edge(p: float, coord: int) -> float:
    """Unit-square perimeter parametrised by p in [0, 4): the coordinate ``coord`` (0 or 1)."""
    side, f = int(p) % 4, p - int(p)
    uv = ((f, 0.0), (1.0, f), (1.0 - f, 1.0), (0.0, 1.0 - f))[side]
    return uv[coord]


# ---------------------------------------------------------------------------- LASA
def log_lasa(
    path: str | os.PathLike[str],
    names: Sequence[str],
    settings: LasaSettings | None = None,
    *,
    field_grid: int = 25,
    streamlines: int = 12,
) -> Path:
    """Record the LASA benchmark in 2-D: one entity subtree per shape.

    For each shape (learned and rolled out as :func:`lmds.lasa_benchmark.evaluate_shape`
    does), under ``lasa/<shape>/`` in normalised units::

        field/arrows              g(x) on a grid, coloured by kappa (grey where M = I)
        field/streamlines         streamlines of g from the demos' starts and the border
        field/locality_boundary   distance to the nearest GP input = locality_radius
        field/identity_ball       M = I inside (radius identity_radius around x*)
        gp_points/kappa           GP inputs coloured by their kappa target
        gp_points/rotation        GP inputs coloured by their rotation angle |theta|
        demos/train, demos/heldout          the 7 demos (5 training, 2 held out)
        rollouts/gpmds/{id,ood,failed}      GP-MDS rollouts from the 48 protocol starts
        rollouts/linear                     the linear DS's rollouts
        starts/{id,ood}           the protocol starts
        attractor                 x*
        results                   the shape's scores (markdown)

    plus ``summary/table`` (markdown table of all shapes) and bar charts
    ``summary/success_<group>/<method>`` (success rate per shape, in the order of
    ``names``). The ``lasa/<shape>/<group>`` entities carry a static y-flip transform so
    that the 2-D views draw y up; the logged values are the normalised coordinates.

    Args:
        path: target ``.rrd`` file (written atomically).
        names: LASA shape names.
        settings: GP-MDS settings; default :class:`lmds.lasa_benchmark.LasaSettings`.
        field_grid: arrows per side of the field grid.
        streamlines: streamlines per shape (the demos' starts first).

    Returns:
        The path written.
    """
    import rerun.blueprint as rrb

    from lmds import lasa
    from lmds.lasa_benchmark import LasaSettings, evaluate_shape

    settings = LasaSettings() if settings is None else settings
    names = list(names)
    for n in names:
        lasa.load(n)  # validates the names before the file is opened
    out = _AtomicRecording(path, f"LASA {lasa.PROTOCOL}: {', '.join(names)}")
    try:
        rec = out.rec
        views = [
            rrb.Spatial2DView(
                name=n,
                origin=f"lasa/{_part(n)}",
                contents=[
                    "+ $origin/**",
                    "- $origin/gp_points/rotation",
                    "- $origin/rollouts/linear",
                ],
            )
            for n in names
        ]
        rec.send_blueprint(
            rrb.Blueprint(
                rrb.Horizontal(
                    rrb.Grid(*views) if len(views) > 1 else views[0],
                    rrb.Vertical(
                        rrb.BarChartView(name="success (all starts)", origin="summary/success_all"),
                        rrb.BarChartView(name="success (OOD starts)", origin="summary/success_ood"),
                        rrb.TextDocumentView(name="table", origin="summary/table"),
                    ),
                    column_shares=[3, 1],
                )
            ),
            make_active=True,
            make_default=True,
        )
        rows: list[dict[str, Any]] = []
        for name in names:
            run = evaluate_shape(name, settings)
            _log_lasa_shape(rec, name, run, field_grid=field_grid, streamlines=streamlines)
            rows.extend(r.to_dict() for r in run.results)
        _log_lasa_summary(rec, names, rows)
    except BaseException:
        out.discard()
        raise
    return out.commit()


def _log_lasa_shape(
    rec: rr.RecordingStream, name: str, run: Any, *, field_grid: int, streamlines: int
) -> None:
    import rerun as rr

    from lmds import lasa

    motion = lasa.load(name)
    starts = lasa.protocol_starts(name)
    model = run.model
    root = f"lasa/{_part(name)}"
    for group in ("field", "gp_points", "demos", "rollouts", "starts", "attractor"):
        rec.log(f"{root}/{group}", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    pts = np.concatenate([motion.positions.reshape(-1, 2), starts.positions])
    lo, hi = pts.min(0), pts.max(0)
    pad = 0.15 * float((hi - lo).max())
    lo, hi = lo - pad, hi + pad
    width = float((hi - lo).max())
    gx = np.linspace(lo[0], hi[0], field_grid)
    gy = np.linspace(lo[1], hi[1], field_grid)
    GX, GY = np.meshgrid(gx, gy)
    P = np.stack([GX.ravel(), GY.ravel()], axis=1)
    G = model.velocity_batch(P)
    theta, kappa = model.parameters_batch(P)
    spacing = min(gx[1] - gx[0], gy[1] - gy[0])
    scale = 0.9 * spacing / max(float(np.linalg.norm(G, axis=1).max()), 1e-12)
    colors = _kappa_colors(kappa)
    colors[(np.abs(kappa) < 1e-12) & (_rotation_angle(theta) < 1e-12)] = _GREY
    line_w = 0.002 * width
    rec.log(
        f"{root}/field/arrows",
        rr.Arrows2D(origins=P, vectors=G * scale, colors=colors, radii=0.05 * spacing),
        static=True,
    )
    seeds = [motion.positions[d][0] for d in range(motion.n_demos)]
    extra = max(streamlines - len(seeds), 0)
    for p in np.linspace(0.0, 4.0, extra, endpoint=False) + 0.5 / max(extra, 1):
        seeds.append(
            lo + (hi - lo) * np.array([0.05 + 0.9 * _edge(p, 0), 0.05 + 0.9 * _edge(p, 1)])
        )
    lines = _streamlines(model, np.array(seeds[:streamlines]), lo, hi, steps=600)
    if lines:
        rec.log(
            f"{root}/field/streamlines",
            rr.LineStrips2D(lines, colors=[(60, 60, 60, 255)], radii=line_w, draw_order=2.0),
            static=True,
        )
    # the boundary often lies outside the drawn box: search a box grown by the radius
    c = float(model.locality_radius)
    boundary = _boundary_lines(
        model,
        np.linspace(lo[0] - c, hi[0] + c, 200),
        np.linspace(lo[1] - c, hi[1] + c, 200),
        lambda uv: uv,
    )
    if boundary:
        rec.log(
            f"{root}/field/locality_boundary",
            rr.LineStrips2D(boundary, colors=[_LOCALITY_COLOR], radii=line_w, draw_order=3.0),
            static=True,
        )
    rec.log(
        f"{root}/field/identity_ball",
        rr.LineStrips2D(
            [_circle(model.attractor, model.identity_radius)],
            colors=[_IDENTITY_COLOR],
            radii=line_w,
            draw_order=3.0,
        ),
        static=True,
    )
    if model.n_points:
        targets = np.asarray(model.targets)
        X = np.asarray(model.X)
        rec.log(
            f"{root}/gp_points/kappa",
            rr.Points2D(
                X, colors=_kappa_colors(targets[:, -1]), radii=0.006 * width, draw_order=5.0
            ),
            static=True,
        )
        rec.log(
            f"{root}/gp_points/rotation",
            rr.Points2D(
                X,
                colors=_angle_colors(_rotation_angle(targets[:, :-1])),
                radii=0.006 * width,
                draw_order=5.0,
            ),
            static=True,
        )
    train = [motion.positions[d] for d in lasa.TRAIN_DEMOS]
    held = [motion.positions[d] for d in lasa.HELDOUT_DEMOS]
    rec.log(
        f"{root}/demos/train",
        rr.LineStrips2D(train, colors=[(31, 119, 180, 180)], radii=1.5 * line_w, draw_order=4.0),
        static=True,
    )
    rec.log(
        f"{root}/demos/heldout",
        rr.LineStrips2D(held, colors=[(31, 119, 180, 110)], radii=line_w, draw_order=4.0),
        static=True,
    )
    runs = run.rollouts["gpmds"]
    groups: dict[str, list[np.ndarray]] = {"id": [], "ood": [], "failed": []}
    for r, is_id in zip(runs, starts.is_id, strict=True):
        key = "failed" if not r.success else ("id" if is_id else "ood")
        groups[key].append(np.asarray(r.path))
    colors_by = {"id": (255, 127, 14, 255), "ood": (214, 39, 40, 255), "failed": (0, 0, 0, 255)}
    for key, paths in groups.items():
        entity = f"{root}/rollouts/gpmds/{key}"
        if paths:
            rec.log(
                entity,
                rr.LineStrips2D(paths, colors=[colors_by[key]], radii=line_w, draw_order=6.0),
                static=True,
            )
    lin = [np.asarray(r.path) for r in run.rollouts.get("linear", [])]
    if lin:
        rec.log(
            f"{root}/rollouts/linear",
            rr.LineStrips2D(lin, colors=[(120, 120, 120, 255)], radii=line_w),
            static=True,
        )
    for key, mask in (("id", starts.is_id), ("ood", ~starts.is_id)):
        rec.log(
            f"{root}/starts/{key}",
            rr.Points2D(
                starts.positions[mask],
                colors=[colors_by[key]],
                radii=0.008 * width,
                labels=[str(s) for s in starts.ids[mask]],
                show_labels=False,
                draw_order=7.0,
            ),
            static=True,
        )
    rec.log(
        f"{root}/attractor",
        rr.Points2D(
            [model.attractor],
            colors=[(0, 0, 0, 255)],
            radii=0.015 * width,
            labels=["x*"],
            draw_order=8.0,
        ),
        static=True,
    )
    lines_md = [
        f"# {name}",
        "",
        "| method | success ID | OOD | all | MRD ID | MRD OOD | DTW | kept |",
    ]
    lines_md.append("|---|---|---|---|---|---|---|---|")
    for r in run.results:
        sr, md = r.success_rate, r.mean_reference_distance
        lines_md.append(
            f"| {r.method} | {sr['id']:.0%} | {sr['ood']:.0%} | {sr['all']:.0%} | "
            f"{md['id']:.4f} | {md['ood']:.4f} | {r.dtw:.4f} | {r.points_kept} |"
        )
    rec.log(
        f"{root}/results",
        rr.TextDocument("\n".join(lines_md), media_type=rr.MediaType.MARKDOWN),
        static=True,
    )


def _log_lasa_summary(
    rec: rr.RecordingStream, names: Sequence[str], rows: Sequence[dict[str, Any]]
) -> None:
    import rerun as rr

    by = {(r["shape"], r["method"]): r for r in rows}
    methods = sorted({r["method"] for r in rows}, key=lambda m: (m != "gpmds", m))
    for group in ("id", "ood", "all"):
        for method in methods:
            values = [by[(n, method)]["success_rate"][group] for n in names if (n, method) in by]
            rec.log(
                f"summary/success_{group}/{method}",
                rr.BarChart(np.asarray(values, dtype=float)),
                static=True,
            )
    table = [
        "# LASA benchmark",
        "",
        "Bars: one per shape, in this order: " + ", ".join(names),
        "",
        "| shape | method | success ID | OOD | all | MRD ID | MRD OOD | DTW | kept |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for n in names:
        for method in methods:
            r = by.get((n, method))
            if r is None:
                continue
            sr, md = r["success_rate"], r["mean_reference_distance"]
            table.append(
                f"| {n} | {method} | {sr['id']:.0%} | {sr['ood']:.0%} | {sr['all']:.0%} | "
                f"{md['id']:.4f} | {md['ood']:.4f} | {r['dtw']:.4f} | {r['points_kept']} |"
            )
    rec.log(
        "summary/table",
        rr.TextDocument("\n".join(table), media_type=rr.MediaType.MARKDOWN),
        static=True,
    )
