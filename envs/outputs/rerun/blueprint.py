"""The default layouts (rerun blueprints) of the task and the LASA recordings.

Both open with the side panels collapsed (blueprint, selection) and the time panel
folded to its one-line bar, so the views get the window. The spatial views draw on a
fixed dark background (:data:`~envs.outputs.rerun.recording.BACKGROUND`), so that the
colours read the same on the viewer's light and dark themes; a text panel states them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from envs.outputs.rerun.recording import BACKGROUND, GRID_COLOR, part

if TYPE_CHECKING:
    from envs.outputs.rerun.framing import Framing
    from envs.outputs.rerun.geometry import SceneGeometry

__all__ = ["EPISODE_GROUPS", "FORCE_VIEW", "PLOT_GROUPS", "lasa_blueprint", "task_blueprint"]

PLOT_GROUPS = (
    ("speed [m/s]", ["plots/speed/**"]),
    ("velocity [m/s]", ["plots/velocity/**"]),
    ("tracking error [-]", ["plots/tracking_error"]),
    ("kappa [-]", ["plots/modulation/kappa"]),
    ("rotation angle [rad]", ["plots/modulation/rotation_angle"]),
    ("teacher [0/1]", ["plots/teacher_active"]),
)
"""Tabs of the per-step time series: (title with the unit, entity filters)."""
FORCE_VIEW = ("contact force [N]: normal force, target, band", ["plots/force/**"])
"""The view of a task that measures a contact force (polish-v2), always in sight."""

EPISODE_GROUPS = (
    ("per episode: 0-1", "fraction"),
    ("count", "count"),
    ("time [s]", "seconds"),
    ("distance [m]", "metres"),
    ("tracking error [-]", "ratio"),
    ("control steps", "steps"),
    ("other", "other"),
)
"""Tabs of the per-episode numbers: (title with the unit, ``episodes/<group>``)."""


def _full_range(timeline: str) -> Any:
    import rerun.blueprint as rrb

    inf = rrb.TimeRangeBoundary.infinite()
    return rrb.VisibleTimeRange(timeline, start=inf, end=inf)


def _panels(timeline: str | None) -> list[Any]:
    import rerun.blueprint as rrb

    out = [rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed")]
    if timeline is None:
        out.append(rrb.TimePanel(state="hidden"))
    else:
        out.append(rrb.TimePanel(state="collapsed", timeline=timeline))
    return out


def task_blueprint(
    geometry: SceneGeometry,
    framing: Framing | None = None,
    floor_z: float | None = None,
    force: bool = False,
) -> Any:
    """The default layout of a task recording.

    Left: three 3-D tabs looking as ``framing`` says (:func:`envs.outputs.rerun.framing.
    frame_task`; rerun's own camera when None) (GP points by kappa, by rotation angle,
    collision geometry with the locality spheres) and the colour key (``run/legend``).
    Right: the run summary (``run/summary``, info and result as markdown), for a task that
    measures a contact force (``force``, polish-v2) the force against its target and band
    (:data:`FORCE_VIEW`, always in sight), the per-step time series (one unit per tab),
    the per-episode numbers (one unit per tab) and the text log. The ground grid lies at
    ``floor_z`` [m] (the floor under the table), not at the table top.
    """
    import rerun as rr
    import rerun.blueprint as rrb

    hide_collision = [f"- {p}" for p in geometry.collision_paths]
    hide_visual = [f"- {p}" for p in geometry.visual_paths]
    scene = [
        "+ world/**",
        *hide_collision,
        "- world/field/locality/spheres",
        "- world/interventions/**",
        "- world/task/region",
    ]
    grid = rrb.LineGrid3D(
        visible=True,
        spacing=0.25,
        plane=rr.components.Plane3D.XY.with_distance(0.0 if floor_z is None else floor_z),
        color=GRID_COLOR,
    )
    eye = None
    if framing is not None:
        eye = rrb.EyeControls3D(
            kind=rrb.components.Eye3DKind.Orbital,
            position=framing.eye,
            look_target=framing.target,
            eye_up=framing.up,
        )

    def view3d(name: str, contents: list[str]) -> Any:
        return rrb.Spatial3DView(
            name=name,
            origin="world",
            contents=contents,
            background=BACKGROUND,
            line_grid=grid,
            eye_controls=eye,
        )

    whole = _full_range("sim_time")

    def series(name: str, contents: list[str]) -> Any:
        return rrb.TimeSeriesView(
            name=name,
            origin="/",
            contents=contents,
            time_ranges=whole,
            plot_legend=rrb.PlotLegend("LeftTop"),
        )

    plots = [series(name, contents) for name, contents in PLOT_GROUPS]
    episodes = [
        series(name, [f"episodes/{group}/**"] + (["plots/points_kept"] if group == "count" else []))
        for name, group in EPISODE_GROUPS
    ]
    log_columns = rrb.TextLogColumns(
        timeline_columns=[rrb.components.TimelineColumn("sim_time")],
        text_log_columns=[rrb.components.TextLogColumn("Body")],
    )
    right: list[Any] = [
        rrb.Tabs(
            rrb.TextDocumentView(name="summary", origin="run/summary"),
            rrb.TextDocumentView(name="run info (JSON)", origin="run/info"),
            rrb.TextDocumentView(name="result (JSON)", origin="run/result"),
        ),
        rrb.Tabs(*plots),
        rrb.Tabs(*episodes),
        rrb.TextLogView(name="log", origin="log", columns=log_columns),
    ]
    shares = [3, 3, 3, 2]
    if force:
        right.insert(1, series(*FORCE_VIEW))
        shares = [3, 3, 3, 2, 2]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Tabs(
                    view3d(
                        "task: GP points by kappa", [*scene, "- world/field/gp_points/rotation"]
                    ),
                    view3d(
                        "task: GP points by rotation angle",
                        [*scene, "- world/field/gp_points/kappa"],
                    ),
                    view3d(
                        "collision geometry, locality spheres",
                        ["+ world/**", *hide_visual, "- world/field/gp_points/rotation"],
                    ),
                ),
                rrb.TextDocumentView(name="colour key", origin="run/legend"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(*right, row_shares=shares),
            column_shares=[3, 2],
        ),
        *_panels("sim_time"),
    )


def lasa_blueprint(
    names: Sequence[str], bounds: dict[str, tuple[np.ndarray, np.ndarray]] | None = None
) -> Any:
    """The layout of a LASA recording.

    One 2-D view per shape (framed on ``bounds[name]`` = (lo (2,), hi (2,)) in normalised
    units, the demos and starts with a margin), with two tabs: the field and the GP
    points with the demos (rollouts hidden), and the GP-MDS rollouts over the demos.
    On the right: the success bars (GP-MDS and linear side by side per shape), the
    colour key and the table of scores.
    """
    import rerun.blueprint as rrb

    def view(n: str, name: str, contents: list[str]) -> Any:
        vb = None
        if bounds and n in bounds:
            lo, hi = bounds[n]
            # the shapes' groups are drawn with y flipped (y up), so the bounds flip too
            vb = rrb.VisualBounds2D(
                x_range=[float(lo[0]), float(hi[0])], y_range=[float(-hi[1]), float(-lo[1])]
            )
        return rrb.Spatial2DView(
            name=name,
            origin=f"lasa/{part(n)}",
            contents=contents,
            background=BACKGROUND,
            visual_bounds=vb,
        )

    views = [
        rrb.Tabs(
            view(
                n,
                f"{n}: field, GP points",
                [
                    "+ $origin/**",
                    "- $origin/gp_points/rotation",
                    "- $origin/rollouts/**",
                    "- $origin/starts/**",
                ],
            ),
            view(
                n,
                f"{n}: GP-MDS rollouts",
                [
                    "+ $origin/**",
                    "- $origin/gp_points/**",
                    "- $origin/field/arrows",
                    "- $origin/field/streamlines",
                    "- $origin/rollouts/linear",
                ],
            ),
            view(
                n,
                f"{n}: linear DS rollouts",
                [
                    "+ $origin/demos/**",
                    "+ $origin/rollouts/linear",
                    "+ $origin/starts/**",
                    "+ $origin/attractor",
                ],
            ),
            view(
                n,
                f"{n}: GP points by rotation angle",
                [
                    "+ $origin/**",
                    "- $origin/rollouts/**",
                    "- $origin/gp_points/kappa",
                    "- $origin/field/arrows",
                ],
            ),
        )
        for n in names
    ]
    bars = [
        rrb.BarChartView(
            name=f"success rate, {group} starts",
            origin=f"summary/success_{group}",
            plot_legend=rrb.PlotLegend("RightBottom"),
        )
        for group in ("all", "ood")
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Grid(*views) if len(views) > 1 else views[0],
            rrb.Vertical(
                *bars,
                rrb.TextDocumentView(name="colour key", origin="summary/legend"),
                rrb.TextDocumentView(name="table", origin="summary/table"),
                row_shares=[2, 2, 2, 3],
            ),
            column_shares=[3, 1],
        ),
        *_panels(None),
    )
