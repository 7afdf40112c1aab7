"""Shared pieces of the rerun recordings: the atomic ``.rrd`` file, colours, names.

Both recordings (:class:`envs.outputs.rerun.hook.RerunHook` and
:func:`envs.outputs.rerun.lasa.log_lasa`) write to a temporary file next to the target
and rename it when done, so a reader never sees a half-written recording.
"""

from __future__ import annotations

import json
import math
import os
import re
import uuid
import weakref
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import rerun as rr

APPLICATION_ID = "lmds-bench"
"""The rerun application id of every recording (one blueprint per application)."""

LMDS_COLOR = (31, 119, 180, 255)
"""Path colour where LMDS drove (RGBA, 0-255)."""
TEACHER_COLOR = (255, 127, 14, 255)
"""Path colour where the teacher drove (RGBA, 0-255)."""
GREY = (150, 150, 150, 255)
LOCALITY_COLOR = (148, 103, 189, 255)
IDENTITY_COLOR = (44, 160, 44, 255)
_KAPPA_RANGE = (-1.0, 1.0)
_ANGLE_RANGE = (0.0, 0.5 * math.pi)  # [rad]; larger angles get the top colour


# ---------------------------------------------------------------------------- files
def _discard(rec: rr.RecordingStream, tmp: Path) -> None:
    try:
        rec.disconnect()
    finally:
        if tmp.exists():
            tmp.unlink()


class AtomicRecording:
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


def part(name: str) -> str:
    """One entity-path part made of characters rerun accepts unescaped."""
    out = _PART.sub("_", name)
    return out or "_"


def colors(values: np.ndarray, vmin: float, vmax: float, cmap: str) -> np.ndarray:
    """RGBA colours, shape (N, 4) uint8, of ``values`` (N,) through a matplotlib colormap."""
    import matplotlib

    t = np.clip((np.asarray(values, dtype=float) - vmin) / (vmax - vmin), 0.0, 1.0)
    return (matplotlib.colormaps[cmap](t) * 255).round().astype(np.uint8)


def kappa_colors(kappa: np.ndarray) -> np.ndarray:
    return colors(kappa, *_KAPPA_RANGE, "coolwarm")


def angle_colors(angle: np.ndarray) -> np.ndarray:
    return colors(angle, *_ANGLE_RANGE, "viridis")


def quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternions, shape (..., 4), to rerun's (x, y, z, w)."""
    return np.ascontiguousarray(np.asarray(wxyz)[..., [1, 2, 3, 0]], dtype=np.float32)


def json_text(obj: Any) -> str:
    return json.dumps(obj, indent=2, default=str, allow_nan=True)


def numeric_items(summary: dict[str, Any]) -> dict[str, float]:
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


def rotation_angle(theta: np.ndarray) -> np.ndarray:
    """|theta| per row, shape (N,), of rotation parameters theta (N, p) [rad]."""
    return np.linalg.norm(np.atleast_2d(theta), axis=1)
