"""The learned field in a task recording: a slice of g(x), streamlines, GP points, locality.

:class:`FieldLogger` draws, after each learning update, the GP-MDS velocity field on a
planar slice through the task region (``world/field/...``, see :mod:`envs.outputs.rerun`).
The streamline and locality-boundary helpers serve the 2-D LASA recording as well.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from envs.outputs.rerun.geometry import Labels
from envs.outputs.rerun.recording import (
    ATTRACTOR_COLOR,
    GREY,
    IDENTITY_ARROW,
    LOCALITY_COLOR,
    STREAMLINE_COLOR,
    angle_colors,
    angle_range,
    clipped,
    kappa_colors,
    kappa_range,
    rotation_angle,
)

if TYPE_CHECKING:
    import rerun as rr

    from lmds.gpmds import GPMDS

__all__ = [
    "FieldLogger",
    "boundary_lines",
    "circle",
    "edge",
    "field_skipped",
    "pick_slice_axis",
    "trace_streamlines",
]

AXES = "xyz"


def pick_slice_axis(X: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> int:
    """The axis normal to the plane the motion lives in: the axis along which the GP
    inputs ``X`` (N, 3) spread least (at least 3 inputs), else the region's thinnest axis
    (``lo``, ``hi`` (3,); z first on ties)."""
    X = np.asarray(X, dtype=float)
    if X.ndim == 2 and len(X) >= 3:
        spread = X.max(axis=0) - X.min(axis=0)
        return int(2 - np.argmin(spread[::-1]))
    ext = np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)
    return int(2 - np.argmin(ext[::-1]))


def trace_streamlines(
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


def boundary_lines(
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


def circle(center: np.ndarray, radius: float, n: int = 64) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n)
    return np.asarray(center)[None, :2] + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def edge(p: float, coord: int) -> float:
    """Unit-square perimeter parametrised by p in [0, 4): the coordinate ``coord`` (0 or 1)."""
    side, f = int(p) % 4, p - int(p)
    uv = ((f, 0.0), (1.0, f), (1.0 - f, 1.0), (0.0, 1.0 - f))[side]
    return uv[coord]


class FieldLogger:
    """Draws a GP-MDS field on a slice of the task region (``world/field/...``).

    Args:
        field_grid: arrows per side of the square grid on the slice (>= 2).
        streamlines: number of streamlines (>= 0).
        max_spheres: at most this many locality spheres (evenly sub-sampled inputs).
        slice_axis: axis (0, 1, 2) normal to the slice; None picks it with
            :func:`pick_slice_axis` (the plane the GP inputs lie in, else the region's
            thinnest axis). The slice passes through the median training input along that
            axis (clipped into the region), else the region's centre.
    """

    def __init__(
        self, field_grid: int, streamlines: int, max_spheres: int, slice_axis: int | None
    ) -> None:
        self.field_grid = field_grid
        self.streamlines = streamlines
        self.max_spheres = max_spheres
        self.slice_axis = slice_axis
        self.labels = Labels()
        """The scene's labels (:func:`envs.outputs.rerun.geometry.log_scene`): x* is
        labelled only where no other label sits."""

    def log(
        self, rec: rr.RecordingStream, model: GPMDS, region: tuple[np.ndarray, np.ndarray]
    ) -> dict[str, Any]:
        """Log the field of a 3-D ``model`` on a slice through ``region`` (lo (3,), hi (3,)) [m].

        Returns what a legend states: ``slice`` (e.g. ``"z = 0.200 m"``), ``kappa_range``
        and ``angle_range`` [rad] (the colour ranges, fitted to this update's data),
        ``kappa_span`` and ``angle_max`` (the data's extremes), ``kappa_clipped`` and
        ``angle_clipped`` (how many GP points lie beyond the colour ranges and are drawn
        in the end colours) and ``n_points``.
        """
        import rerun as rr

        lo = np.asarray(region[0], dtype=float).reshape(3)
        hi = np.asarray(region[1], dtype=float).reshape(3)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        ext = hi - lo
        X = np.asarray(model.X)
        if self.slice_axis is None:
            axis = pick_slice_axis(X, lo, hi)
        else:
            axis = self.slice_axis
        a, b = [i for i in range(3) if i != axis]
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
        targets = np.asarray(model.targets)
        p = targets.shape[1] - 1 if targets.ndim == 2 else 0
        kap_t = targets[:, p] if len(X) else np.zeros(0)
        ang_t = rotation_angle(targets[:, :p]) if len(X) else np.zeros(0)
        k_range = kappa_range(np.concatenate([np.ravel(kappa), kap_t]))
        a_range = angle_range(ang_t)
        colors = kappa_colors(kappa, k_range)
        identity = (np.abs(kappa) < 1e-12) & (rotation_angle(theta) < 1e-12)
        colors[identity] = IDENTITY_ARROW
        radii = np.where(identity, 0.03 * spacing, 0.07 * spacing).astype(np.float32)
        rec.log(
            "world/field/arrows",
            rr.Arrows3D(origins=P, vectors=G * scale, colors=colors, radii=radii),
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
        rec.log("world/field/slice", rr.LineStrips3D([corners], colors=[GREY], radii=0.001))
        if self.streamlines:
            m = self.streamlines
            perim = np.linspace(0.0, 4.0, m, endpoint=False) + 0.5 / m
            inset = 0.05
            ua = s_lo[a] + (s_hi[a] - s_lo[a]) * np.array(
                [inset + (1 - 2 * inset) * edge(p, 0) for p in perim]
            )
            vb = s_lo[b] + (s_hi[b] - s_lo[b]) * np.array(
                [inset + (1 - 2 * inset) * edge(p, 1) for p in perim]
            )
            seeds = plane(np.stack([ua, vb], axis=1))
            box_lo = np.minimum(lo, s_lo)
            box_hi = np.maximum(hi, s_hi)
            lines = trace_streamlines(model, seeds, box_lo, box_hi)
            rec.log(
                "world/field/streamlines",
                rr.LineStrips3D(lines, colors=[STREAMLINE_COLOR], radii=0.001)
                if lines
                else rr.Clear(recursive=False),
            )
        if len(X):
            r = 0.006  # wider than the path strips, so the points stay in sight
            rec.log(
                "world/field/gp_points/kappa",
                rr.Points3D(X, colors=kappa_colors(kap_t, k_range), radii=r),
            )
            rec.log(
                "world/field/gp_points/rotation",
                rr.Points3D(X, colors=angle_colors(ang_t, a_range), radii=r),
            )
            c = float(model.locality_radius)
            pick = X[np.linspace(0, len(X) - 1, min(len(X), self.max_spheres)).round().astype(int)]
            if self.max_spheres:
                rec.log(
                    "world/field/locality/spheres",
                    rr.Ellipsoids3D(
                        centers=pick,
                        half_sizes=np.full((len(pick), 3), c),
                        colors=[(*LOCALITY_COLOR[:3], 40)],
                        fill_mode="majorwireframe",
                        line_radii=0.0005,
                    ),
                )
            gu2 = np.linspace(s_lo[a], s_hi[a], 64)
            gv2 = np.linspace(s_lo[b], s_hi[b], 64)
            lines = [plane(line) for line in boundary_lines(model, gu2, gv2, plane)]
            rec.log(
                "world/field/locality/boundary",
                rr.LineStrips3D(lines, colors=[LOCALITY_COLOR], radii=0.0015)
                if lines
                else rr.Clear(recursive=False),
            )
        x_star = np.asarray(model.attractor, dtype=float)
        # one label per place: the target site at x* (if any) already names it
        text = self.labels.claim("x*", x_star, "world/field/attractor")
        labels = None if text is None else [text]
        rec.log(
            "world/field/attractor",
            rr.Points3D([x_star], colors=[ATTRACTOR_COLOR], radii=0.008, labels=labels),
        )
        return {
            "slice": f"{AXES[axis]} = {level:.3f} m",
            "kappa_range": k_range,
            "angle_range": a_range,
            "kappa_span": (float(kap_t.min()), float(kap_t.max())) if len(X) else None,
            "angle_max": float(ang_t.max()) if len(X) else None,
            "kappa_clipped": clipped(kap_t, k_range),
            "angle_clipped": clipped(ang_t, a_range),
            "n_points": len(X),
        }


def field_skipped(rec: rr.RecordingStream, episode: int, model: Any) -> bool:
    """Log why the field is not drawn, if it is not: a learner that is not 3-D, or one
    that offers no GP-MDS modulation (``X``, ``targets``, ``parameters_batch``); the
    points kept and the rest of the recording are logged either way."""
    import rerun as rr

    from envs.teaching.hooks import offers_modulation

    if model.dim != 3:
        why = f"the learner is {model.dim}-D (the world is 3-D)"
    elif not offers_modulation(model):
        why = f"the learner ({type(model).__name__}) offers no GP-MDS modulation to draw"
    else:
        return False
    rec.log(
        "log/run",
        rr.TextLog(f"episode {episode}: field not drawn, {why}", level=rr.TextLogLevel.WARN),
    )
    return True
