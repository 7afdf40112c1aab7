"""Time series of a task recording: the buffered control steps and the ``plots/`` series.

A :class:`StepBuffer` keeps every logged control step in preallocated columns;
:func:`flush_steps` sends them with ``send_columns`` (body transforms, the end-effector
point, speeds, velocities, tracking error, kappa, rotation angle, teacher activity; for a
task that measures a contact force, the normal force and its arrow at the contact).
:func:`declare_series` names and colours the series once per recording.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from envs.outputs.rerun.recording import LMDS_COLOR, TEACHER_COLOR, quat_xyzw

if TYPE_CHECKING:
    import mujoco
    import rerun as rr

    from envs.outputs.rerun.geometry import SceneGeometry
    from envs.robot.tool import ContactForce

__all__ = ["ForceSensor", "StepBuffer", "declare_series", "flush_steps"]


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
        self.force: np.ndarray | None = None  # the contact-force columns, see with_force
        self.force_vec = self.force_at = self.force_target = np.empty((0,))

    def with_force(self) -> StepBuffer:
        """Add the contact-force columns: normal force [N], force vector (3,) [N], its
        point of application (3,) [m], the target [N]."""
        c = self.capacity
        self.force = np.empty(c)
        self.force_vec = np.empty((c, 3))
        self.force_at = np.empty((c, 3))
        self.force_target = np.empty(c)
        return self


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
FORCE_SERIES = {
    "plots/force/normal": ("normal force [N]", (230, 60, 160), 2.0),
    "plots/force/target": ("target [N]", (200, 200, 200), 1.5),
    "plots/force/band_low": ("band low [N]", (120, 200, 120), 1.0),
    "plots/force/band_high": ("band high [N]", (120, 200, 120), 1.0),
}
"""The contact-force series of a task that measures one (polish-v2): the normal force
against its target and the accepted band (``target * (1 -+ band)``)."""
FORCE_COLOR = (230, 60, 160, 255)
FORCE_ARROW_SCALE = 0.004
"""Length of the ``world/contact_force`` arrow per newton [m/N] (10 N: 4 cm)."""
FORCE_ARROW_RADIUS = 0.0025
"""Radius of the ``world/contact_force`` arrow's shaft [m], thick enough to show through
the translucent tool."""
VELOCITY = {
    # commanded: light shades, thin; achieved: saturated, thick
    "commanded": ([(255, 160, 160), (160, 230, 160), (160, 195, 255)], 1.0),
    "achieved": ([(214, 39, 40), (30, 150, 30), (31, 100, 200)], 2.5),
}


def declare_series(rec: rr.RecordingStream, force: bool = False) -> None:
    """Log the static names, colours and widths of the ``plots/...`` series (with
    ``force``: also the contact-force series)."""
    import rerun as rr

    series = {**SERIES, **FORCE_SERIES} if force else SERIES
    for path, (name, color, width) in series.items():
        rec.log(path, rr.SeriesLines(names=[name], colors=[color], widths=[width]), static=True)
    for which, (cols, width) in VELOCITY.items():
        rec.log(
            f"plots/velocity/{which}",
            rr.SeriesLines(names=[f"{which} v{a}" for a in "xyz"], colors=cols, widths=[width] * 3),
            static=True,
        )


def flush_steps(
    rec: rr.RecordingStream,
    buf: StepBuffer | None,
    geometry: SceneGeometry | None,
    force: ForceSensor | None = None,
) -> None:
    """Send the buffered steps as columns (body transforms, ``world/ee``, ``plots/...``;
    with ``force``, its band too) and empty the buffer."""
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
    if buf.force is not None:
        scalars["plots/force/normal"] = buf.force[:n]
        scalars["plots/force/target"] = buf.force_target[:n]
        if force is not None and force.band > 0.0:
            scalars["plots/force/band_low"] = np.full(n, force.low)
            scalars["plots/force/band_high"] = np.full(n, force.high)
        rec.send_columns(
            "world/contact_force",
            indexes=index,
            columns=rr.Arrows3D.columns(
                origins=buf.force_at[:n],
                vectors=buf.force_vec[:n] * FORCE_ARROW_SCALE,
                colors=np.tile(np.array(FORCE_COLOR, np.uint8), (n, 1)),
                radii=np.full(n, FORCE_ARROW_RADIUS, np.float32),
            ).partition(np.ones(n, dtype=np.int64)),
        )
    for path, values in scalars.items():
        rec.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=values))
    buf.n = 0


class ForceSensor:
    """The tool-surface force of a task that measures one, for the force columns.

    Args:
        sensor: the measurement (:class:`envs.robot.tool.ContactForce`).
        target: the target normal force [N].
        band: the accepted relative deviation from ``target`` (0.3: +-30 %), 0 for none.
    """

    def __init__(self, sensor: ContactForce, target: float, band: float = 0.0) -> None:
        self.sensor = sensor
        self.target = float(target)
        self.band = float(band)
        self.low = self.target * (1.0 - self.band)
        """The band's lower end [N]."""
        self.high = self.target * (1.0 + self.band)
        """The band's upper end [N]."""

    @classmethod
    def from_info(
        cls, model: mujoco.MjModel, data: mujoco.MjData, info: dict[str, Any]
    ) -> ForceSensor | None:
        """The sensor of a task whose geometry has a ``force`` block (polish-v2:
        ``tool_geom``, ``surface_geom``, ``target_n``, ``band``), else None."""
        from envs.robot.tool import ContactForce

        geometry = info.get("geometry")
        spec = geometry.get("force") if isinstance(geometry, dict) else None
        if not isinstance(spec, dict) or not spec.get("tool_geom"):
            return None
        sensor = ContactForce(model, data, str(spec["tool_geom"]), str(spec["surface_geom"]))
        return cls(sensor, float(spec["target_n"]), float(spec.get("band") or 0.0))

    def record(self, buf: StepBuffer, i: int, ee: np.ndarray) -> None:
        """Row ``i`` of the force columns: the force now; without contact, a zero arrow at
        the end effector ``ee`` (3,) [m]."""
        reading = self.sensor.read()
        assert buf.force is not None
        buf.force[i] = reading.normal
        buf.force_target[i] = self.target
        buf.force_vec[i] = reading.vector
        buf.force_at[i] = reading.point if reading.n_contacts else ee
