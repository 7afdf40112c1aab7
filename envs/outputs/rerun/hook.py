"""The rerun recording of a task run: :class:`RerunHook`, a :class:`~envs.teaching.hooks.RunHook`.

The hook keeps the per-episode state (teacher stretches, the end-effector path) and
delegates the drawing: :class:`~envs.outputs.rerun.geometry.SceneGeometry` (scene and
transforms), :mod:`~envs.outputs.rerun.series` (buffered time series),
:class:`~envs.outputs.rerun.field.FieldLogger` (the learned field) and
:mod:`~envs.outputs.rerun.blueprint` (the layout). Entity paths: :mod:`envs.outputs.rerun`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from envs.exceptions import ConfigError, StateError
from envs.outputs.rerun.blueprint import task_blueprint
from envs.outputs.rerun.field import FieldLogger, field_skipped
from envs.outputs.rerun.framing import frame_task
from envs.outputs.rerun.geometry import SceneGeometry, arm_base, log_scene
from envs.outputs.rerun.perturb import PerturbationDrawing
from envs.outputs.rerun.recording import (
    LMDS_COLOR,
    MARKDOWN,
    TEACHER_COLOR,
    AtomicRecording,
    json_text,
    numeric_items,
    part,
)
from envs.outputs.rerun.series import ForceSensor, StepBuffer, declare_series, flush_steps
from envs.outputs.rerun.summary import legend_markdown, metric_group, summary_markdown

if TYPE_CHECKING:
    import mujoco
    import rerun as rr

    from envs.teaching.hooks import StepRecord
    from lmds.gpmds import GPMDS

__all__ = ["RerunHook"]


class RerunHook(PerturbationDrawing):
    """A :class:`envs.teaching.hooks.RunHook` that writes a rerun recording of a task run.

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
        slice_axis: axis (0, 1, 2) normal to the field slice; None picks the plane the
            GP inputs lie in (the axis of their smallest spread; with fewer than 3 inputs
            the thinnest axis of the task region, z on ties). The slice passes through the
            median training input along that axis (clipped into the region).
        trail_every: the current episode's trail (``world/trail``) is re-logged every
            ``trail_every``-th logged step (>= 1), at most ``trail_points`` points.
        flush_rows: logged steps buffered before they are sent to the file.

    Raises:
        ConfigError: an argument is out of range (a ``ValueError``).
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
        trail_every: int = 10,
        trail_points: int = 300,
    ) -> None:
        if int(every) < 1:
            raise ConfigError(f"every must be >= 1, got {every}")
        if int(field_grid) < 2:
            raise ConfigError(f"field_grid must be >= 2, got {field_grid}")
        if int(streamlines) < 0 or int(max_spheres) < 0:
            raise ConfigError("streamlines and max_spheres must be >= 0")
        if slice_axis is not None and slice_axis not in (0, 1, 2):
            raise ConfigError(f"slice_axis must be 0, 1, 2 or None, got {slice_axis}")
        if int(flush_rows) < 1:
            raise ConfigError(f"flush_rows must be >= 1, got {flush_rows}")
        if int(trail_every) < 1 or int(trail_points) < 2:
            raise ConfigError("trail_every must be >= 1 and trail_points >= 2")
        self.trail_every = int(trail_every)
        self.trail_points = int(trail_points)
        self.path = Path(path)
        self.every = int(every)
        self.field_grid = int(field_grid)
        self.streamlines = int(streamlines)
        self.max_spheres = int(max_spheres)
        self.slice_axis = slice_axis
        self.flush_rows = int(flush_rows)
        self._file: AtomicRecording | None = None
        self._geometry: SceneGeometry | None = None
        self._buf: StepBuffer | None = None
        self._force: ForceSensor | None = None
        self._field = FieldLogger(self.field_grid, self.streamlines, self.max_spheres, slice_axis)
        self._t_offset = 0.0
        self._t_last = 0.0
        self._ee_last = np.zeros(3)
        self._global_step = 0
        self._episode = 0
        self._phase = "train"
        self._title = ""
        self._info: dict[str, Any] = {}
        self._episodes: list[dict[str, Any]] = []
        self._reset_episode()

    # ------------------------------------------------------------------ lifecycle
    @property
    def rec(self) -> rr.RecordingStream:
        """The recording stream (after :meth:`run_start`)."""
        if self._file is None or not self._file.open:
            raise StateError("RerunHook: run_start() has not been called or the file is closed")
        return self._file.rec

    def close(self) -> Path:
        """Write the pending data and rename the file onto :attr:`path`; returns the path."""
        if self._file is None:
            raise StateError("RerunHook.close(): nothing recorded (run_start was not called)")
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
            raise StateError("RerunHook.run_start() called twice; use one hook per run")
        self._file = AtomicRecording(self.path, f"{task} / {arm}")
        rec = self.rec
        # the camera from the task's geometry; where the arm's wrist sits on what the task
        # draws or polishes, the arm is drawn translucent (envs.outputs.rerun.framing)
        framing = frame_task(info, arm_base(model))
        alpha = None if framing is None else framing.arm_alpha
        geometry = SceneGeometry(model, data, moving_alpha=alpha)
        self._geometry = geometry
        self._buf = StepBuffer(self.flush_rows, len(geometry.moving))
        self._force = ForceSensor.from_info(model, data, info)  # polish-v2's contact force
        if self._force is not None:
            self._buf.with_force()
        rec.send_blueprint(
            task_blueprint(geometry, framing, geometry.floor_z, self._force is not None),
            make_active=True,
            make_default=True,
        )
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._field.labels = log_scene(rec, geometry, info)  # one label per text and place
        self._title = f"{task} on {arm}"
        self._info = info
        _log_documents(rec, self._title, info)
        declare_series(rec, self._force is not None)
        self._set_time(0.0)
        legend = rr.TextDocument(legend_markdown(None, self._band()), media_type=MARKDOWN)
        rec.log("run/legend", legend)
        rec.log("log/run", rr.TextLog(f"run start: task {task}, arm {arm}"))

    def episode_start(self, episode: int, phase: str, data: mujoco.MjData) -> None:
        """Start an episode: its time starts where the previous one ended."""
        self._episode = int(episode)
        self._phase = str(phase)
        self._t_offset = self._t_last
        self._reset_episode()

    def step(self, record: StepRecord, data: mujoco.MjData) -> None:
        """Keep every ``every``-th step (and every teacher take-over and release)."""
        self._ee_last = record.ee_position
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
            if len(self._path) % self.trail_every == 0:
                self._log_trail(t)
        buf = self._buf
        if buf is None:
            raise StateError("RerunHook.step() before run_start()")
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
        if self._force is not None:
            self._force.record(buf, i, record.ee_position)
        buf.n = i + 1
        if buf.n == buf.capacity:
            self._flush()

    def _teacher_changed(self, record: StepRecord, active: bool, t: float) -> None:

        pos = np.array(record.ee_position, dtype=float)
        # the stretch boundary belongs to both stretches, so the coloured strips join
        self._path.append(pos)
        self._path_teacher.append(self._teacher_prev)
        self._path.append(pos.copy())
        self._path_teacher.append(active)
        self._teacher_prev = active
        self._set_time(t)
        if active:
            self._teacher_since = record.time
            self._teacher_from = pos
        _log_teacher(self.rec, self._episode, active, record.time, pos, self._teacher_since)

    def learning_update(
        self, episode: int, model: GPMDS, region: tuple[np.ndarray, np.ndarray]
    ) -> None:
        """Log the learned field on a slice through ``region``, the GP points and locality."""
        import rerun as rr

        rec = self.rec
        self._set_time()
        rec.log("plots/points_kept", rr.Scalars([float(model.n_points)]))
        if field_skipped(rec, episode, model):
            return
        field = self._field.log(rec, model, region)
        rec.log(
            "run/legend",
            rr.TextDocument(legend_markdown(field, self._band()), media_type=MARKDOWN),
        )

    def episode_end(self, episode: int, phase: str, summary: dict[str, Any]) -> None:
        """Log the episode's path, its interventions and its summary numbers."""
        import rerun as rr

        self._flush()
        rec = self.rec
        self._set_time()
        ep = int(episode)
        if self._teacher_prev:  # the teacher drove to the end: its stretch ends here
            t_end = self._t_last - self._t_offset
            _log_teacher(rec, ep, False, t_end, None, self._teacher_since)
        rec.log("world/trail", rr.Clear(recursive=False))  # the path below replaces it
        if self._path:
            _log_path(rec, ep, str(phase), np.array(self._path), self._path_teacher)
        numbers = {k: v for k, v in numeric_items(summary).items() if k not in ("episode", "phase")}
        n_steps = max(self._step_in_episode, 1)
        numbers.setdefault("teacher_fraction", self._n_teacher_steps / n_steps)
        if self._n_err:
            numbers.setdefault("tracking_error_mean", self._err_sum / self._n_err)
            numbers.setdefault("tracking_error_max", self._err_max)
        for key, value in numbers.items():
            rec.log(f"episodes/{metric_group(key)}/{part(key)}", rr.Scalars([value]))
        self._episodes.append({"episode": ep, "phase": str(phase), **numbers})
        _log_episode_line(rec, ep, str(phase), summary, numbers)

    def run_end(self, result: dict[str, Any]) -> None:
        """Log the result document and write the file."""
        import rerun as rr

        rec = self.rec
        self._flush()
        self._set_time()
        _log_documents(rec, self._title, self._info, result, self._episodes)
        ets = result.get("episodes_to_convergence")
        rec.log(
            "log/run",
            rr.TextLog(
                f"run end: converged {result.get('converged')}, solved {result.get('solved')}, "
                f"episodes to convergence {ets}"
            ),
        )
        self.close()

    # ------------------------------------------------------------------ internals
    def _log_trail(self, t: float) -> None:
        """The current episode's path so far (at most ``trail_points`` points)."""
        import rerun as rr

        n = len(self._path)
        if n < 2:
            return
        keep = np.unique(np.linspace(0, n - 1, min(n, self.trail_points)).round().astype(int))
        strips, colors, _ = _strips(
            np.array(self._path)[keep], [self._path_teacher[i] for i in keep]
        )
        if strips:
            self._set_time(t)
            self.rec.log("world/trail", rr.LineStrips3D(strips, colors=colors, radii=0.0015))

    def _band(self) -> tuple[float, float, float] | None:
        """The contact force's target and band [N] for the colour key, or None."""
        f = self._force
        return None if f is None else (f.target, f.low, f.high)

    def _flush(self) -> None:
        buf = self._buf
        if buf is None or buf.n == 0:
            return
        flush_steps(self.rec, buf, self._geometry, self._force)


def _strips(
    pts: np.ndarray, who: list[bool]
) -> tuple[list[np.ndarray], list[tuple[int, ...]], list[np.ndarray]]:
    """Split a path (N, 3) at the changes of driver: strips, their colours, the teacher's."""
    flags = np.asarray(who, dtype=bool)
    cut = np.flatnonzero(np.diff(flags.astype(np.int8))) + 1
    strips, colors, teacher = [], [], []
    for seg, flag in zip(np.split(pts, cut), np.split(flags, cut), strict=True):
        if len(seg) < 2:
            continue
        strips.append(seg)
        colors.append(TEACHER_COLOR if flag[0] else LMDS_COLOR)
        if flag[0]:
            teacher.append(seg)
    return strips, colors, teacher


def _log_teacher(
    rec: rr.RecordingStream,
    episode: int,
    active: bool,
    t: float,
    pos: np.ndarray | None,
    since: float,
) -> None:
    """A take-over (``active``) or release at episode time ``t`` [s]; ``pos`` None: the
    episode's end."""
    import rerun as rr

    where = "" if pos is None else ", x = (" + ", ".join(f"{c:.3f}" for c in pos) + ") m"
    if active:
        text = f"episode {episode}: teacher takes over at t = {t:.3f} s{where}"
        level = rr.TextLogLevel.WARN
    else:
        at = "the episode's end" if pos is None else f"t = {t:.3f} s"
        text = f"episode {episode}: teacher releases at {at}{where}, after {t - since:.3f} s"
        level = rr.TextLogLevel.INFO
    rec.log("log/teacher", rr.TextLog(text, level=level))


def _log_path(
    rec: rr.RecordingStream, ep: int, phase: str, pts: np.ndarray, who: list[bool]
) -> None:
    """An episode's path (thin, by driver) and the teacher's stretches (thicker)."""
    import rerun as rr

    strips, colors, teacher_strips = _strips(pts, who)
    if strips:
        rec.log(
            f"world/paths/{part(phase)}/episode_{ep:04d}",
            rr.LineStrips3D(strips, colors=colors, radii=0.0015),
        )
    if teacher_strips:
        rec.log(
            f"world/interventions/episode_{ep:04d}",
            rr.LineStrips3D(teacher_strips, colors=[TEACHER_COLOR], radii=0.0035),
        )


def _log_episode_line(
    rec: rr.RecordingStream,
    ep: int,
    phase: str,
    summary: dict[str, Any],
    numbers: dict[str, float],
) -> None:
    """One short, rounded log line per episode: verdict, duration, interventions, points."""
    import rerun as rr

    ok = summary.get("success")
    verdict = "success" if ok else ("failure" if ok is not None else "done")
    details = [f"{numbers['duration_s']:.2f} s"] if "duration_s" in numbers else []
    for key, label in (("interventions", "intervention(s)"), ("points_total", "points")):
        if key in numbers:
            details.append(f"{numbers[key]:g} {label}")
    if summary.get("failure"):
        details.append(str(summary["failure"]))
    rec.log(
        "log/run",
        rr.TextLog(
            ", ".join([f"episode {ep} ({phase}): {verdict}", *details]),
            level=rr.TextLogLevel.INFO if ok or ok is None else rr.TextLogLevel.WARN,
        ),
    )


def _log_documents(
    rec: rr.RecordingStream,
    title: str,
    info: dict[str, Any],
    result: dict[str, Any] | None = None,
    episodes: list[dict[str, Any]] | None = None,
) -> None:
    """``run/info`` (or ``run/result`` once there is a result) as JSON, and ``run/summary``."""
    import rerun as rr

    md = rr.MediaType.MARKDOWN
    if result is None:
        doc = f"# {title}\n\n```json\n{json_text(info, digits=6)}\n```"
        rec.log("run/info", rr.TextDocument(doc, media_type=md), static=True)
    else:
        doc = f"```json\n{json_text(result, digits=6)}\n```"
        rec.log("run/result", rr.TextDocument(doc, media_type=md), static=True)
    summary = summary_markdown(title, info, result, episodes or [])
    rec.log("run/summary", rr.TextDocument(summary, media_type=md), static=True)
