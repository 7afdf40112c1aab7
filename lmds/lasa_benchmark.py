"""The LASA handwriting benchmark (protocol ``lasa-rollouts-v4``).

For each shape, GP-MDS reshapes the linear original ``f(x) = -x`` (normalised
units, target at the origin) with the protocol's training demos; the learned
field and the unmodulated linear baseline are rolled out from the protocol's 48
starts (:func:`lmds.lasa.protocol_starts`) and scored:

- ``success_rate``: fraction of rollouts whose status is ``target`` (ID = the 12
  ``id_trajectory`` starts, OOD = the 36 ``ood_ring`` and ``ood_trajectory``
  starts, all = 48);
- ``mean_reference_distance``: :func:`lmds.metrics.mean_reference_distance`
  against each start's reference demo, averaged over the group;
- ``dtw``: :func:`lmds.metrics.dtw_distance` of the rollout from each of the 7
  demos' first points against that demo, averaged; ``swept_area`` likewise with
  :func:`lmds.metrics.swept_error_area`;
- ``velocity_mse_heldout``: :func:`lmds.metrics.velocity_mse` on demos 5 and 6;
- ``points_kept``, ``learn_s`` (wall time of the five ``add_demonstration``
  calls) and ``query_us`` (mean wall time of one single-point ``velocity`` call
  over the held-out positions).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lmds import lasa
from lmds._parallel import map_ordered
from lmds.dynamics import LinearDS
from lmds.exceptions import InvalidInputError
from lmds.gpmds import GPMDS
from lmds.metrics import dtw_distance, mean_reference_distance, swept_error_area, velocity_mse
from lmds.rollout import RolloutResult, rollout

METHODS = ("gpmds", "linear")


@dataclass(frozen=True)
class LasaSettings:
    """GP-MDS settings of the benchmark: one default for all 30 shapes (normalised units).

    Attributes mirror the :class:`lmds.gpmds.GPMDS` keyword arguments; ``gain``
    is the gain of the linear original dynamics [1/s].
    """

    lengthscale: float = 0.15
    signal_var: float = 1.0
    noise_var: float = 0.1
    angle_tol: float = 0.1
    speed_tol: float | None = 0.2
    min_attractor_distance: float = 0.05
    kappa_floor: float = -0.9
    gain: float = 1.0

    def __post_init__(self) -> None:
        # Build one model, so a bad value fails here with GPMDS's typed error,
        # before any shape is run.
        GPMDS(LinearDS(np.zeros(2), gain=self.gain), **self.gpmds_kwargs())

    def gpmds_kwargs(self) -> dict[str, Any]:
        """The keyword arguments for :class:`GPMDS`."""
        kw = dataclasses.asdict(self)
        kw.pop("gain")
        return kw

    def replace(self, **changes: Any) -> LasaSettings:
        """A copy with some fields changed; unknown names raise InvalidInputError."""
        valid = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - valid)
        if unknown:
            raise InvalidInputError(
                f"unknown LASA setting(s) {unknown}; valid: {', '.join(sorted(valid))}"
            )
        return dataclasses.replace(self, **changes)


@dataclass
class ShapeResult:
    """Scores of one method on one shape (see the module docstring)."""

    shape: str
    method: str
    success_rate: dict[str, float]
    mean_reference_distance: dict[str, float]
    dtw: float
    swept_area: float
    velocity_mse_heldout: float
    points_kept: int
    learn_s: float
    query_us: float
    statuses: dict[str, int]
    failed_starts: list[str]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict with the field names above."""
        return dataclasses.asdict(self)


def learn(name: str, settings: LasaSettings = LasaSettings()) -> tuple[GPMDS, float]:
    """Learn GP-MDS for one shape from the protocol's training demos.

    Returns:
        The model and the learning wall time [s].
    """
    motion = lasa.load(name)
    train = motion.training_data()
    model = GPMDS(LinearDS(np.zeros(2), gain=settings.gain), **settings.gpmds_kwargs())
    t0 = time.perf_counter()
    for d in lasa.TRAIN_DEMOS:
        rows = train.demo == d
        model.add_demonstration(train.X[rows], train.Xdot[rows])
    return model, time.perf_counter() - t0


def _query_us(field: Any, X: np.ndarray) -> float:
    t0 = time.perf_counter()
    for x in X:
        field.velocity(x)
    return (time.perf_counter() - t0) / len(X) * 1e6


def _group_means(values: np.ndarray, is_id: np.ndarray) -> dict[str, float]:
    return {
        "id": float(values[is_id].mean()),
        "ood": float(values[~is_id].mean()),
        "all": float(values.mean()),
    }


@dataclass
class ShapeRun:
    """Everything computed for one shape: scores, the model, rollouts (for plots)."""

    results: list[ShapeResult]
    model: GPMDS
    rollouts: dict[str, list[RolloutResult]]


def evaluate_shape(name: str, settings: LasaSettings = LasaSettings()) -> ShapeRun:
    """Run both methods on one shape; see the module docstring for the scores."""
    motion = lasa.load(name)
    starts = lasa.protocol_starts(name)
    held = motion.heldout()
    model, learn_s = learn(name, settings)
    linear = model.original
    fields: dict[str, Any] = {"gpmds": model, "linear": linear}
    results: list[ShapeResult] = []
    all_rollouts: dict[str, list[RolloutResult]] = {}
    for method in METHODS:
        field = fields[method]
        runs = [rollout(field, x0) for x0 in starts.positions]
        all_rollouts[method] = runs
        success = np.array([r.success for r in runs], dtype=float)
        mrd = np.array(
            [
                mean_reference_distance(r.path, motion.positions[d])
                for r, d in zip(runs, starts.reference_demo, strict=True)
            ]
        )
        own = [rollout(field, motion.positions[d][0]) for d in range(lasa.N_DEMOS)]
        dtw = float(np.mean([dtw_distance(r.path, motion.positions[d]) for d, r in enumerate(own)]))
        area = float(
            np.mean([swept_error_area(r.path, motion.positions[d]) for d, r in enumerate(own)])
        )
        statuses: dict[str, int] = {}
        for r in runs:
            statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
        results.append(
            ShapeResult(
                shape=name,
                method=method,
                success_rate=_group_means(success, starts.is_id),
                mean_reference_distance=_group_means(mrd, starts.is_id),
                dtw=dtw,
                swept_area=area,
                velocity_mse_heldout=velocity_mse(field, held.X, held.Xdot),
                points_kept=model.n_points if method == "gpmds" else 0,
                learn_s=learn_s if method == "gpmds" else 0.0,
                query_us=_query_us(field, held.X[::4]),
                statuses=statuses,
                failed_starts=[
                    str(i) for i, r in zip(starts.ids, runs, strict=True) if not r.success
                ],
            )
        )
    return ShapeRun(results, model, all_rollouts)


def _worker(args: tuple[str, LasaSettings, str | None]) -> list[dict[str, Any]]:
    name, settings, plots_dir = args
    run = evaluate_shape(name, settings)
    if plots_dir is not None:
        from lmds.plots import plot_lasa_shape

        plot_lasa_shape(name, run, plots_dir)
    return [r.to_dict() for r in run.results]


def run_benchmark(
    names: Sequence[str],
    settings: LasaSettings = LasaSettings(),
    *,
    workers: int = 2,
    plots_dir: str | None = None,
    progress: Callable[[int, int, list[dict[str, Any]]], None] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate shapes (in parallel over ``workers`` processes), in the given order.

    Args:
        names: LASA shape names (see :data:`lmds.lasa.NAMES`).
        settings: GP-MDS settings.
        workers: processes; 1 runs in this process.
        plots_dir: folder for one PNG per shape, or None.
        progress: called as ``progress(done, total, results_of_that_shape)``.

    Returns:
        The results as dicts (:meth:`ShapeResult.to_dict`), shape by shape, gpmds first.
    """
    for n in names:
        lasa.load(n)  # validates the names before any work starts
    jobs = [(n, settings, plots_dir) for n in names]
    out: list[dict[str, Any]] = []
    results: Iterable[list[dict[str, Any]]]
    pool = None
    if workers <= 1 or len(jobs) <= 1:
        results = map(_worker, jobs)
    else:
        # Workers ignore SIGINT and die with this process; leaving the loop early (an
        # exception, Ctrl-C) ends them at once (lmds._parallel).
        pool = map_ordered(_worker, jobs, min(workers, len(jobs)))
        results = (res for _, res in pool)
    try:
        for i, res in enumerate(results, 1):
            out.extend(res)
            if progress is not None:
                progress(i, len(jobs), res)
    except BaseException:
        if pool is not None:
            pool.close()  # ends the workers before the clean-up
        if plots_dir is not None:  # a plot cut short by the interruption
            for tmp in Path(plots_dir).glob(".*.png.tmp"):
                tmp.unlink(missing_ok=True)
        raise
    return out


def summarise(results: Sequence[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per method over all shapes: means of success rates and distances, median MSE."""
    summary: dict[str, dict[str, float]] = {}
    for method in METHODS:
        rows = [r for r in results if r["method"] == method]
        if not rows:
            continue
        s: dict[str, float] = {"shapes": len(rows)}
        for key in ("success_rate", "mean_reference_distance"):
            for g in ("id", "ood", "all"):
                s[f"{key}_{g}"] = float(np.mean([r[key][g] for r in rows]))
        s["dtw"] = float(np.mean([r["dtw"] for r in rows]))
        s["swept_area"] = float(np.mean([r["swept_area"] for r in rows]))
        mse = [r["velocity_mse_heldout"] for r in rows]
        s["velocity_mse_heldout_median"] = float(np.median(mse))
        s["velocity_mse_heldout_mean"] = float(np.mean(mse))
        s["points_kept_mean"] = float(np.mean([r["points_kept"] for r in rows]))
        s["learn_s_mean"] = float(np.mean([r["learn_s"] for r in rows]))
        s["learn_s_max"] = float(np.max([r["learn_s"] for r in rows]))
        s["query_us_mean"] = float(np.mean([r["query_us"] for r in rows]))
        summary[method] = s
    return summary


def format_row(r: dict[str, Any]) -> str:
    """One table line for a result dict."""
    sr, md = r["success_rate"], r["mean_reference_distance"]
    return (
        f"{r['shape']:<17} {r['method']:<6} {sr['id']:>6.0%} {sr['ood']:>6.0%} {sr['all']:>6.0%} "
        f"{md['id']:>7.4f} {md['ood']:>7.4f} {r['dtw']:>7.4f} {r['velocity_mse_heldout']:>8.4f} "
        f"{r['points_kept']:>5d} {r['learn_s'] * 1e3:>7.1f} {r['query_us']:>7.1f}"
    )


TABLE_HEADER = (
    f"{'shape':<17} {'method':<6} {'ok ID':>6} {'ok OOD':>6} {'ok all':>6} "
    f"{'MRD ID':>7} {'MRD OOD':>7} {'DTW':>7} {'MSE ho':>8} {'kept':>5} {'learn':>7} {'query':>7}\n"
    f"{'':<17} {'':<6} {'':>6} {'':>6} {'':>6} {'':>7} {'':>7} {'':>7} {'':>8} {'':>5} "
    f"{'[ms]':>7} {'[us]':>7}"
)
