"""Time series of a task recording: the buffered control steps and the ``plots/`` series.

A :class:`StepBuffer` keeps every logged control step in preallocated columns;
:func:`flush_steps` sends them with ``send_columns`` (body transforms, the end-effector
point, speeds, velocities, tracking error, kappa, rotation angle, teacher activity).
:func:`declare_series` names and colours the series once per recording.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from envs.outputs.rerun.recording import LMDS_COLOR, TEACHER_COLOR, quat_xyzw

if TYPE_CHECKING:
    import rerun as rr

    from envs.outputs.rerun.geometry import SceneGeometry

__all__ = ["StepBuffer", "declare_series", "flush_steps"]


class StepBuffer:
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


def declare_series(rec: rr.RecordingStream) -> None:
    """Log the static names and colours of the ``plots/...`` series."""
    import rerun as rr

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


def flush_steps(
    rec: rr.RecordingStream, buf: StepBuffer | None, geometry: SceneGeometry | None
) -> None:
    """Send the buffered steps as columns (body transforms, ``world/ee``, ``plots/...``)
    and empty the buffer."""
    import rerun as rr

    if buf is None or buf.n == 0:
        return
    n = buf.n
    index = [
        rr.TimeColumn("sim_time", duration=buf.t[:n]),
        rr.TimeColumn("episode", sequence=buf.episode[:n]),
        rr.TimeColumn("step", sequence=buf.step[:n]),
    ]
    assert geometry is not None
    quat = quat_xyzw(buf.quat[:n])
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
