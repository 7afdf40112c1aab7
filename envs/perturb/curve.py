"""One point of a robustness curve: the perturbed evaluation at one scale, summarised."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["curve_line", "curve_point"]


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _max(values: Sequence[float]) -> float | None:
    return float(np.max(values)) if values else None


def curve_point(kind: str, scale: float, episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """The entry of ``result["perturbed"]`` for one scale.

    Args:
        kind: the profile's kind, ``"force"`` (push, lift) or ``"jump"``.
        scale: the scale.
        episodes: the perturbed evaluation episodes' summaries at this scale (each with
            ``success``, ``time_to_recover_s``, ``max_deviation_m``, ``cause`` and its
            ``pushes`` or ``jumps``).

    Returns:
        ``scale``; ``impulse_Ns`` and ``force_N`` (force: the mean over the pushes
        applied, [N s], [N]) or ``jump_m`` (the mean jump [m]); ``success_rate``;
        ``recovered_rate`` (episodes whose every perturbation was recovered from);
        ``time_to_recover_s_mean`` / ``_max`` over the recovered; ``max_deviation_m_mean``
        / ``_max``; ``failures_push`` and ``failures_after`` (counts by cause);
        with a force sensor ``force_error_after_recontact_n_mean``; then ``episodes``.
    """
    n = len(episodes)
    out: dict[str, Any] = {"scale": float(scale)}
    if kind == "jump":
        events = [e for ep in episodes for e in ep["jumps"] if e["applied"]]
        out["jump_m"] = _mean([e["distance_m"] for e in events])
    else:
        events = [e for ep in episodes for e in ep["pushes"] if e["applied"]]
        out["impulse_Ns"] = _mean([e["impulse_Ns"] for e in events])
        out["force_N"] = _mean([e["magnitude_N"] for e in events])
    recovered = [ep["time_to_recover_s"] for ep in episodes if ep["time_to_recover_s"] is not None]
    deviations = [ep["max_deviation_m"] for ep in episodes if ep["max_deviation_m"] is not None]
    out.update(
        {
            "success_rate": sum(bool(ep["success"]) for ep in episodes) / n if n else None,
            "recovered_rate": len(recovered) / n if n else None,
            "time_to_recover_s_mean": _mean(recovered),
            "time_to_recover_s_max": _max(recovered),
            "max_deviation_m_mean": _mean(deviations),
            "max_deviation_m_max": _max(deviations),
            "failures_push": sum(ep["cause"] == "push" for ep in episodes),
            "failures_after": sum(ep["cause"] == "after" for ep in episodes),
        }
    )
    if any("force_error_after_recontact_n" in ep for ep in episodes):
        fe = [
            ep["force_error_after_recontact_n"]
            for ep in episodes
            if ep.get("force_error_after_recontact_n") is not None
        ]
        out["force_error_after_recontact_n_mean"] = _mean(fe)
    out["episodes"] = episodes
    return out


def curve_line(profile: str, point: dict[str, Any]) -> str:
    """One line of progress for a curve point, e.g. ``push-v1 x2: 19.6 N s, 5/6 ...``."""
    eps = point["episodes"]
    size = (
        f"jump {point['jump_m'] * 100:.1f} cm"
        if "jump_m" in point and point["jump_m"] is not None
        else f"{point.get('impulse_Ns') or 0.0:.1f} N s ({point.get('force_N') or 0.0:.0f} N)"
    )
    ttr = point["time_to_recover_s_mean"]
    dev = point["max_deviation_m_max"]
    return (
        f"  perturbed {profile} x{point['scale']:g}: {size}, "
        f"{sum(e['success'] for e in eps)}/{len(eps)} succeeded, "
        f"recovered {sum(e['time_to_recover_s'] is not None for e in eps)}/{len(eps)}"
        + (f" in {ttr:.2f} s mean" if ttr is not None else "")
        + (f", deviation up to {dev * 100:.1f} cm" if dev is not None else "")
        + f", failures: {point['failures_push']} push, {point['failures_after']} after"
    )
