"""Figures of learned fields (matplotlib, drawn off-screen with the Agg backend)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from lmds import lasa


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_lasa_shape(name: str, run: Any, out_dir: str | os.PathLike[str]) -> Path:
    """One PNG for a shape: streamlines of the learned field, demos, rollouts, GP points.

    Args:
        name: LASA shape name.
        run: a :class:`lmds.lasa_benchmark.ShapeRun`.
        out_dir: folder to write ``<name>.png`` into (created if needed).

    Returns:
        The path of the PNG.
    """
    plt = _pyplot()
    from matplotlib.lines import Line2D

    motion = lasa.load(name)
    starts = lasa.protocol_starts(name)
    model = run.model
    method = getattr(run, "learner", "gpmds")
    n_kept = model.n_points
    has_inputs = n_kept > 0 and hasattr(model, "X")
    pts = np.concatenate([motion.positions.reshape(-1, 2), starts.positions])
    lo, hi = pts.min(0), pts.max(0)
    pad = 0.15 * (hi - lo).max()
    lo, hi = lo - pad, hi + pad
    gx = np.linspace(lo[0], hi[0], 160)
    gy = np.linspace(lo[1], hi[1], 160)
    G = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)
    V = model.velocity_batch(G).reshape(len(gy), len(gx), 2)
    fig, ax = plt.subplots(figsize=(7.5, 7))
    speed = np.linalg.norm(V, axis=2)
    ax.streamplot(
        gx,
        gy,
        V[..., 0],
        V[..., 1],
        color=speed,
        cmap="Greys",
        density=1.4,
        linewidth=0.6,
        arrowsize=0.7,
    )
    # locality region: where some training input is within the support radius
    if has_inputs and hasattr(model, "locality_radius"):
        from scipy.spatial import cKDTree

        dmin, _ = cKDTree(model.X).query(G)
        ax.contour(
            gx,
            gy,
            dmin.reshape(len(gy), len(gx)),
            levels=[model.locality_radius],
            colors="tab:purple",
            linewidths=1.0,
            linestyles="--",
        )
    if hasattr(model, "identity_radius"):
        ax.add_patch(
            plt.Circle((0, 0), model.identity_radius, fill=False, color="tab:green", lw=1.0)
        )
    for d in range(motion.n_demos):
        style = "-" if d in lasa.TRAIN_DEMOS else ":"
        ax.plot(*motion.positions[d].T, style, color="tab:blue", lw=1.2, alpha=0.7)
    for r, is_id in zip(run.rollouts[method], starts.is_id, strict=True):
        color = "tab:orange" if is_id else "tab:red"
        if not r.success:
            color = "black"
        ax.plot(*r.path.T, color=color, lw=0.9)
        ax.plot(*r.path[0], "o", color=color, ms=3)
    if has_inputs and hasattr(model, "targets"):
        sc = ax.scatter(
            *model.X.T, c=model.targets[:, 1], cmap="coolwarm", s=6, vmin=-1, vmax=1, zorder=3
        )
        fig.colorbar(sc, ax=ax, shrink=0.7, label="kappa target of kept GP points")
    elif has_inputs:
        ax.scatter(*model.X.T, color="tab:purple", s=6, zorder=3, label="kept points")
    ax.plot(0, 0, "k*", ms=10)
    res = {r.method: r for r in run.results}[method]
    label = "GP-MDS" if method == "gpmds" else method
    ax.set_title(
        f"{name}: {label}, {n_kept} points kept\nsuccess ID "
        f"{res.success_rate['id']:.0%}, OOD {res.success_rate['ood']:.0%}; "
        f"MRD {res.mean_reference_distance['id']:.3f} / {res.mean_reference_distance['ood']:.3f}",
        fontsize=9,
    )
    ax.legend(
        handles=[
            Line2D([], [], color="tab:blue", label="demos (train solid, held-out dotted)"),
            Line2D([], [], color="tab:orange", label="rollouts from ID starts"),
            Line2D([], [], color="tab:red", label="rollouts from OOD starts"),
            Line2D([], [], color="black", label="failed rollouts"),
            Line2D([], [], color="tab:purple", ls="--", label="locality boundary (M = I outside)"),
            Line2D([], [], color="tab:green", label="identity ball (M = I inside)"),
        ],
        loc="lower left",
        fontsize=7,
    )
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (normalised)")
    ax.set_ylabel("y (normalised)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.png"
    tmp = out / f".{name}.png.tmp"
    fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)
    os.replace(tmp, path)
    return path
