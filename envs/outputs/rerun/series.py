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


SERIES = {
    "plots/speed/commanded": ("commanded", (230, 75, 75), 1.5),
    "plots/speed/achieved": ("achieved", (60, 150, 240), 2.5),
    "plots/speed/lmds": ("LMDS", (60, 190, 90), 1.5),
    "plots/tracking_error": ("tracking error", (230, 75, 75), 1.5),
    "plots/modulation/kappa": ("kappa", (160, 110, 220), 1.5),
    "plots/modulation/rotation_angle": ("rotation angle [rad]", (190, 130, 60), 1.5),
    "plots/teacher_active": ("teacher active", TEACHER_COLOR[:3], 1.5),
    "plots/points_kept": ("points kept (learning updates)", (30, 190, 200), 2.5),
}
"""Name, colour and width of each single ``plots/...`` series."""
VELOCITY = {
    # commanded: light shades, thin; achieved: saturated, thick
    "commanded": ([(255, 160, 160), (160, 230, 160), (160, 195, 255)], 1.0),
    "achieved": ([(214, 39, 40), (30, 150, 30), (31, 100, 200)], 2.5),
}


def declare_series(rec: rr.RecordingStream) -> None:
    """Log the static names, colours and widths of the ``plots/...`` series."""
    import rerun as rr

    for path, (name, color, width) in SERIES.items():
        rec.log(path, rr.SeriesLines(names=[name], colors=[color], widths=[width]), static=True)
    for which, (cols, width) in VELOCITY.items():
        rec.log(
            f"plots/velocity/{which}",
            rr.SeriesLines(names=[f"{which} v{a}" for a in "xyz"], colors=cols, widths=[width] * 3),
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
            colors=np.where(
                buf.teacher[:n, None] > 0.5,
                np.array(TEACHER_COLOR, np.uint8),
                np.array(LMDS_COLOR, np.uint8),
            ).astype(np.uint8),
            radii=np.full(n, 0.009, np.float32),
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
