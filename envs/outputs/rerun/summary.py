"""Markdown texts of a task recording: the run summary, the colour key, metric groups."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from envs.outputs.rerun.recording import (
    ATTRACTOR_COLOR,
    IDENTITY_ARROW,
    LMDS_COLOR,
    LOCALITY_COLOR,
    STREAMLINE_COLOR,
    TEACHER_COLOR,
    hex_color,
)
from envs.outputs.rerun.series import FORCE_ARROW_SCALE, FORCE_COLOR

__all__ = [
    "HEADLINE",
    "fmt",
    "headline_table",
    "legend_markdown",
    "metric_group",
    "summary_markdown",
]

_COUNTS = ("points", "interventions", "correction_pairs", "corrections", "cycles", "good_cycles")


def metric_group(key: str) -> str:
    """The unit group of an episode number, the ``<group>`` of ``episodes/<group>/<key>``:
    ``fraction`` (0-1: success, contact, teacher_fraction), ``count``, ``seconds`` (``*_s``),
    ``metres`` (``*_m``), ``ratio`` (tracking errors), ``steps`` or ``other``."""
    k = key.rsplit(".", 1)[-1]
    if k == "steps":
        return "steps"
    if k.startswith("tracking_error"):
        return "ratio"
    if k.endswith("_s"):
        return "seconds"
    if k.endswith("_m"):
        return "metres"
    if k in ("success", "contact") or k.endswith(("_fraction", "_rate")):
        return "fraction"
    if k.startswith(_COUNTS) or k.endswith(("_count", "_in_a_row")):
        return "count"
    return "other"


def fmt(value: Any) -> str:
    """A short text of a value: floats to 4 significant digits, bools as yes/no."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    if value is None:
        return "-"
    return str(value)


def legend_markdown(
    field: dict[str, Any] | None, force: tuple[float, float, float] | None = None
) -> str:
    """The colour key of the 3-D views; ``field`` is what
    :meth:`envs.outputs.rerun.field.FieldLogger.log` returned (None before the first update);
    ``force`` (target, band low, band high) [N] for a task that measures a contact force."""
    lines = [
        f"**Path, trail, end-effector dot:** blue `{hex_color(LMDS_COLOR)}` = LMDS drives, "
        f"orange `{hex_color(TEACHER_COLOR)}` = the teacher drives. The trail is the current "
        "episode so far; each episode's path stays after it ends.",
    ]
    if force is not None:
        target, low, high = force
        lines.append(
            f"**Contact force:** magenta `{hex_color(FORCE_COLOR)}` arrow at the tool's contact "
            f"(the surface's push, {1000 * FORCE_ARROW_SCALE:.0f} mm per N). Plot: normal force "
            f"(magenta) against the target {target:.3g} N (light grey) and the accepted band "
            f"{low:.3g} to {high:.3g} N (green)."
        )
    if field is None:
        lines.append("**Field:** drawn after the first learning update.")
        return "\n\n".join(lines)
    k0, k1 = field["kappa_range"]
    a0, a1 = field["angle_range"]
    n = field["n_points"]
    span = field.get("kappa_span")
    data = f"; data {span[0]:.2f} to {span[1]:.2f}" if span else ""
    amax = field.get("angle_max")
    adata = f"; data max {amax:.2f} rad" if amax is not None else ""
    lines += [
        f"**Field g(x) = M(x) f(x)** on the slice {field['slice']}. Arrows and GP points by "
        f"kappa (speed change): coolwarm from blue = {k0:.2f} (slower) through white = 0 to "
        f"red = {k1:.2f} (faster){_clip_note(field.get('kappa_clipped'), n)}{data}. Thin "
        f"grey `{hex_color(IDENTITY_ARROW)}` arrows: M = I (beyond the locality radius).",
        f"**GP points by rotation angle:** viridis from purple = {a0:.2f} rad to yellow = "
        f"{a1:.2f} rad{_clip_note(field.get('angle_clipped'), n)}{adata}. {n} points.",
        f"Streamlines light grey `{hex_color(STREAMLINE_COLOR)}`; locality boundary (M = I "
        f"outside) violet `{hex_color(LOCALITY_COLOR)}`; attractor x* yellow "
        f"`{hex_color(ATTRACTOR_COLOR)}`.",
    ]
    return "\n\n".join(lines)


def _clip_note(n_clipped: int | None, n: int) -> str:
    """What the colour key says about the values beyond a range (2nd-98th percentile)."""
    if not n_clipped:
        return " (range: 2nd-98th percentile of the data)"
    return (
        f" (range: 2nd-98th percentile; values beyond are clipped to the end colours, "
        f"{n_clipped} of {n} points)"
    )


def _table(rows: Sequence[tuple[str, Any]]) -> list[str]:
    out = ["| | |", "|---|---|"]
    out += [f"| {k} | {fmt(v)} |" for k, v in rows]
    return out


HEADLINE = (
    ("converged", "converged"),
    ("solved", "solved"),
    ("episodes_to_convergence", "episodes to convergence"),
    ("evaluation_success_rate", "evaluation success"),
    ("correction_time_s", "teacher time [s]"),
    ("points_kept", "points"),
)
"""The key result figures, first in the summary: (result key, column title). A key is
looked up in the result, then in its ``metrics``; absent keys are left out."""


def headline_table(result: dict[str, Any]) -> list[str]:
    """The key figures of a result (:data:`HEADLINE`) as one compact markdown table
    (a header row and one row of values); empty when none is present."""
    metrics = result.get("metrics") if isinstance(result.get("metrics"), dict) else {}
    cols = []
    for key, title in HEADLINE:
        if key in result:
            cols.append((title, result[key]))
        elif key in metrics:
            cols.append((title, metrics[key]))
    if not cols:
        return []
    return [
        "| " + " | ".join(t for t, _ in cols) + " |",
        "|" + "---|" * len(cols),
        "| " + " | ".join(fmt(v) for _, v in cols) + " |",
    ]


def summary_markdown(
    title: str,
    info: dict[str, Any],
    result: dict[str, Any] | None = None,
    episodes: Sequence[dict[str, Any]] = (),
) -> str:
    """The run summary: the key result figures first (one compact table, once the run
    ended), what ran (teacher, seed), the metrics and a table of the episodes."""
    lines = [f"# {title}", ""]
    ran = f"teacher {fmt(info.get('teacher'))}, seed {fmt(info.get('seed'))}"
    if result is None:
        lines += [ran, "", "*Run in progress: the result is written at the end.*"]
        return "\n".join(lines)
    lines += headline_table(result)
    lines += ["", ran]
    metrics = result.get("metrics")
    if isinstance(metrics, dict) and metrics:
        lines += ["", "## Metrics", ""]
        lines += _table(sorted(metrics.items()))
    if episodes:
        cols = [
            c
            for c in ("success", "duration_s", "interventions", "points_total", "teacher_fraction")
            if any(c in e for e in episodes)
        ]
        lines += ["", "## Episodes", ""]
        lines.append("| episode | phase | " + " | ".join(cols) + " |")
        lines.append("|---" * (len(cols) + 2) + "|")
        for e in episodes:
            vals = [fmt(bool(e[c]) if c == "success" and c in e else e.get(c)) for c in cols]
            lines.append(f"| {e['episode']} | {e['phase']} | " + " | ".join(vals) + " |")
    return "\n".join(lines)
