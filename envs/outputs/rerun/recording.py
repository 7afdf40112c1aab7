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

from envs.exceptions import StateError

if TYPE_CHECKING:
    import rerun as rr

APPLICATION_ID = "lmds-bench"
"""The rerun application id of every recording (one blueprint per application)."""

# The spatial views draw on a fixed dark background (BACKGROUND), whatever the viewer's
# theme, so that every colour below reads the same on the light and the dark theme.
BACKGROUND = (28, 31, 38, 255)
"""Background of the 2-D and 3-D views (RGBA, 0-255)."""
LMDS_COLOR = (86, 170, 255, 255)
"""Path colour where LMDS drove (RGBA, 0-255)."""
TEACHER_COLOR = (255, 140, 26, 255)
"""Path colour where the teacher drove (RGBA, 0-255)."""
GREY = (150, 150, 150, 255)
IDENTITY_ARROW = (105, 105, 110, 255)  # field arrows where M = I (dim, thin)
STREAMLINE_COLOR = (200, 200, 205, 255)
ATTRACTOR_COLOR = (255, 230, 60, 255)
LOCALITY_COLOR = (190, 140, 255, 255)
IDENTITY_COLOR = (80, 220, 120, 255)
GRID_COLOR = (110, 110, 120, 110)
MARKDOWN = "text/markdown"
"""The media type of the recordings' text documents (``rr.MediaType.MARKDOWN``)."""
KAPPA_CMAP = "coolwarm"
ANGLE_CMAP = "viridis"
_KAPPA_MIN_SPAN = 0.1
_ANGLE_MIN_SPAN = 0.1  # [rad]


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
            raise StateError(f"recording {self.path} was already closed")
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


RANGE_PERCENTILES = (2.0, 98.0)
"""The colour ranges span these percentiles of the data; values beyond are clipped, so a
few extreme values do not wash the rest out."""


def kappa_range(kappa: np.ndarray) -> tuple[float, float]:
    """A colour range for kappa values (white = 0, no speed change): [lo, hi] with lo
    the 2nd percentile (at most -0.1) and hi the 98th (at least 0.1) of the finite
    values (:data:`RANGE_PERCENTILES`). Values beyond are clipped to the end colours.
    Each side of 0 is scaled on its own (:func:`kappa_colors`), so a long tail of
    speed-ups does not wash out the slow-downs."""
    k = np.asarray(kappa, dtype=float).ravel()
    k = k[np.isfinite(k)]
    lo, hi = (float(q) for q in np.percentile(k, RANGE_PERCENTILES)) if k.size else (0.0, 0.0)
    return min(lo, -_KAPPA_MIN_SPAN), max(hi, _KAPPA_MIN_SPAN)


def angle_range(angle: np.ndarray) -> tuple[float, float]:
    """A colour range for rotation angles [rad]: [0, a] with a the 98th percentile of the
    angles (:data:`RANGE_PERCENTILES`), at least 0.1 rad. Larger angles are clipped."""
    a = np.asarray(angle, dtype=float).ravel()
    a = a[np.isfinite(a)]
    top = float(np.percentile(a, RANGE_PERCENTILES[1])) if a.size else 0.0
    return 0.0, max(top, _ANGLE_MIN_SPAN)


def clipped(values: np.ndarray, vrange: tuple[float, float]) -> int:
    """How many finite ``values`` lie outside ``vrange`` (drawn in the end colours)."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]
    return int(np.count_nonzero((v < vrange[0]) | (v > vrange[1])))


def kappa_colors(kappa: np.ndarray, vrange: tuple[float, float] | None = None) -> np.ndarray:
    """RGBA (N, 4) of kappa (N,) on ``coolwarm``: white at 0, full blue at ``vrange[0]``
    (< 0), full red at ``vrange[1]`` (> 0), each side linear (a diverging scale centred on
    0); default range :func:`kappa_range`. Values beyond the range get the end colours."""
    import matplotlib

    lo, hi = vrange or kappa_range(kappa)
    lo, hi = min(float(lo), -1e-12), max(float(hi), 1e-12)
    k = np.asarray(kappa, dtype=float)
    t = np.where(k < 0.0, 0.5 - 0.5 * k / lo, 0.5 + 0.5 * k / hi)
    t = np.clip(np.nan_to_num(t, nan=0.5), 0.0, 1.0)
    return (matplotlib.colormaps[KAPPA_CMAP](t) * 255).round().astype(np.uint8)


def angle_colors(angle: np.ndarray, vrange: tuple[float, float] | None = None) -> np.ndarray:
    """RGBA (N, 4) of angles (N,) [rad] on ``viridis`` over ``vrange`` (default
    :func:`angle_range`)."""
    return colors(angle, *(vrange or angle_range(angle)), ANGLE_CMAP)


def hex_color(rgba: tuple[int, ...]) -> str:
    """``#rrggbb`` of an RGBA tuple (0-255)."""
    return "#" + "".join(f"{int(c):02x}" for c in rgba[:3])


def rounded(obj: Any, digits: int = 4) -> Any:
    """``obj`` with every float rounded to ``digits`` significant digits (dicts, lists kept)."""
    if isinstance(obj, dict):
        return {k: rounded(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [rounded(v, digits) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return float(f"{x:.{digits}g}") if math.isfinite(x) else x
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternions, shape (..., 4), to rerun's (x, y, z, w)."""
    return np.ascontiguousarray(np.asarray(wxyz)[..., [1, 2, 3, 0]], dtype=np.float32)


def json_text(obj: Any, digits: int | None = None) -> str:
    """Indented JSON of ``obj``; floats rounded to ``digits`` significant digits if given."""
    return json.dumps(
        obj if digits is None else rounded(obj, digits), indent=2, default=str, allow_nan=True
    )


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
