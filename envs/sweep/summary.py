"""The summary of a sweep, computed from the records in its store."""

from __future__ import annotations

from typing import Any

__all__ = ["format_table", "summarise_records", "summarise_suite"]


def summarise_suite(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, arm, teacher[, learner]): rates and means over the seeds.

    Args:
        results: records of a store (:mod:`envs.sweep.store`) or plain result documents;
            records whose ``run_status`` is not ``ok`` count as ``failed`` only.

    Returns:
        Rows sorted by task, arm, teacher, learner: ``runs`` (results), ``failed``,
        ``converged_rate`` (runs whose loop converged), ``solved_rate`` (converged and
        the held-out evaluation passed), ``episodes_to_convergence_mean``,
        ``evaluation_success_rate``,
        ``correction_time_s_mean`` [s], ``points_kept_mean``, the real-time factors and
        ``wall_s`` (sum of the runs' times) [s]; rates and means are None without results.
    """
    from envs.teaching.result import upgrade

    groups: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for r in map(upgrade, results):
        ident = (r["task"], r["arm"], r["teacher"], r.get("learner") or "")
        groups.setdefault(ident, []).append(r)
    rows = []
    for (task, arm, teacher, learner), group in sorted(groups.items()):
        rs = [r for r in group if r.get("run_status", "ok") == "ok"]
        n = len(rs)
        ets = [r["episodes_to_convergence"] for r in rs if r["episodes_to_convergence"] is not None]
        row: dict[str, Any] = {"task": task, "arm": arm, "teacher": teacher}
        if learner:
            row["learner"] = learner
        row.update(
            {
                "runs": n,
                "failed": len(group) - n,
                "converged_rate": sum(r["converged"] for r in rs) / n if n else None,
                "solved_rate": sum(r["solved"] for r in rs) / n if n else None,
                "episodes_to_convergence_mean": sum(ets) / len(ets) if ets else None,
                "evaluation_success_rate": (
                    sum(r["evaluation_success_rate"] for r in rs) / n if n else None
                ),
                "correction_time_s_mean": sum(r["correction_time_s"] for r in rs) / n
                if n
                else None,
                "points_kept_mean": sum(r["points_kept"] for r in rs) / n if n else None,
                "real_time_factor_train": _mean_rtf(rs, "train"),
                "real_time_factor_eval": _mean_rtf(rs, "eval"),
                "wall_s": sum(r["timings"]["total_s"] for r in rs),
            }
        )
        rows.append(row)
    return rows


def summarise_records(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Rows (:func:`summarise_suite`) and the counts of a store's records."""
    failed = [r for r in records if r.get("run_status", "ok") != "ok"]
    return {"summary": summarise_suite(records), "runs": len(records), "failed": len(failed)}


def _mean_rtf(rs: list[dict[str, Any]], phase: str) -> float:
    sim = sum(r["timings"][f"{phase}_sim_s"] for r in rs)
    wall = sum(r["timings"][f"{phase}_wall_s"] for r in rs)
    return sim / wall if wall > 0 else 0.0


def _fmt(value: Any, spec: str, width: int) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:>{width}{spec}}"


def format_table(rows: list[dict[str, Any]]) -> str:
    """The summary rows as a fixed-width text table."""
    learner = any("learner" in r for r in rows)
    head = f"{'task':<18} {'arm':<5} {'teacher':<8} " + (f"{'learner':<10} " if learner else "")
    head += (
        f"{'runs':>4} {'failed':>6} {'converged':>9} {'solved':>6} {'episodes':>8} "
        f"{'eval':>6} {'corr s':>7} "
        f"{'points':>7} {'RTF tr':>7} {'RTF ev':>7}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        line = f"{r['task']:<18} {r['arm']:<5} {r['teacher']:<8} "
        if learner:
            line += f"{r.get('learner', ''):<10} "
        line += (
            f"{r['runs']:>4} {r['failed']:>6} {_fmt(r['converged_rate'], '.0%', 9)} "
            f"{_fmt(r['solved_rate'], '.0%', 6)} "
            f"{_fmt(r['episodes_to_convergence_mean'], '.1f', 8)} "
            f"{_fmt(r['evaluation_success_rate'], '.0%', 6)} "
            f"{_fmt(r['correction_time_s_mean'], '.1f', 7)} "
            f"{_fmt(r['points_kept_mean'], '.0f', 7)} "
            f"{r['real_time_factor_train']:>6.1f}x {r['real_time_factor_eval']:>6.1f}x"
        )
        lines.append(line)
    return "\n".join(lines)
