"""The default layouts (rerun blueprints) of the task and the LASA recordings."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from envs.outputs.rerun.recording import part

if TYPE_CHECKING:
    from envs.outputs.rerun.geometry import SceneGeometry

__all__ = ["lasa_blueprint", "task_blueprint"]


def task_blueprint(geometry: SceneGeometry) -> Any:
    """The default layout of a task recording: three 3-D views, the plots, the logs."""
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


def lasa_blueprint(names: Sequence[str]) -> Any:
    """The layout of a LASA recording: one 2-D view per shape, the success bars, the table."""
    import rerun.blueprint as rrb

    views = [
        rrb.Spatial2DView(
            name=n,
            origin=f"lasa/{part(n)}",
            contents=[
                "+ $origin/**",
                "- $origin/gp_points/rotation",
                "- $origin/rollouts/linear",
            ],
        )
        for n in names
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Grid(*views) if len(views) > 1 else views[0],
            rrb.Vertical(
                rrb.BarChartView(name="success (all starts)", origin="summary/success_all"),
                rrb.BarChartView(name="success (OOD starts)", origin="summary/success_ood"),
                rrb.TextDocumentView(name="table", origin="summary/table"),
            ),
            column_shares=[3, 1],
        )
    )
