"""Sweep throughput benchmark: prints figures, asserts nothing.

    python benchmarks/bench_sweep.py [--seeds 0-1] [--trivial 200] [--json PATH]

Measured side by side in one process, each on a fresh store in a temporary folder:

1. Runs per minute for a subset of the default suite (every task on the WAM, teachers
   perfect and none, default settings, ``--seeds``) on ``local`` with 1 and 2 workers and
   on ``ray`` (a local instance with 2 CPUs; skipped when Ray is not installed). The wall
   time includes starting the workers, as a user sees it.
2. Scheduling overhead per run: a job that does nothing (``envs.sweep.job.trivial``), run
   ``--trivial`` times on a backend already started and warmed by 10 such calls, wall time
   divided by the count: dispatch, result transfer and the driver's atomic JSON write of
   each record.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "disable")

from envs.sweep.backends import make_backend
from envs.sweep.job import trivial
from envs.sweep.runner import run_sweep
from envs.sweep.spec import Job, parse_seeds, plan, suite_spec
from envs.sweep.store import Store

CONFIGS = (("local", 1), ("local", 2), ("ray", 2))


def _available(name: str) -> bool:
    if name != "ray":
        return True
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def _sweep(jobs: list[Job], backend: str, workers: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        be = make_backend(backend, workers=workers)
        out = run_sweep(jobs, Store(tmp), be, progress=False)
        wall = time.perf_counter() - t0
        assert out.done == len(jobs) and out.failed == 0, out
    return wall


def _overhead(backend: str, workers: int, n: int) -> tuple[float, float]:
    """(start-up + 10 warm-up calls [s], per-call overhead [s]) on one backend instance:
    dispatch, result transfer and the driver's atomic record write, as in run_sweep."""
    jobs = _trivial_jobs(n)
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(tmp)
        t0 = time.perf_counter()
        be = make_backend(backend, workers=workers)
        try:
            for _ in be.run(trivial, [j.to_dict() for j in jobs[:10]]):
                pass
            warm = time.perf_counter() - t0
            t1 = time.perf_counter()
            for res in be.run(trivial, [j.to_dict() for j in jobs]):
                store.write(jobs[res.index], str(res.index).zfill(64), res.status, res.value, 0.0)
            per_call = (time.perf_counter() - t1) / n
        finally:
            be.close()
    return warm, per_call


def _trivial_jobs(n: int) -> list[Job]:
    return [Job("trivial", "none", "none", s, {}, {"i": s}) for s in range(n)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0", help="seeds of the suite subset (default 0)")
    ap.add_argument("--trivial", type=int, default=200, help="trivial jobs (default 200)")
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args()
    spec = dataclasses.replace(suite_spec(), arms=("wam",), seeds=tuple(parse_seeds(args.seeds)))
    jobs = plan(spec)
    print(
        f"suite subset: {len(jobs)} run(s), every task on wam, perfect and none, seeds {args.seeds}"
    )
    print(f"machine: {os.cpu_count()} CPU(s), load average {os.getloadavg()[0]:.2f}")
    figures: dict[str, dict[str, float]] = {}
    for backend, workers in CONFIGS:
        name = f"{backend} x{workers}"
        if not _available(backend):
            print(f"{name:<9} skipped: Ray is not installed (pip install 'lmds-bench[ray]')")
            continue
        wall = _sweep(jobs, backend, workers)
        small, overhead = _overhead(backend, workers, args.trivial)
        figures[name] = {
            "runs": len(jobs),
            "wall_s": wall,
            "runs_per_minute": len(jobs) / wall * 60,
            "overhead_ms_per_run": overhead * 1e3,
            "startup_s": small,
        }
        print(
            f"{name:<9} {len(jobs)} runs in {wall:6.1f} s = {len(jobs) / wall * 60:5.1f} runs/min, "
            f"overhead {overhead * 1e3:6.2f} ms/run, start-up + 10 trivial runs {small:5.2f} s"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh, indent=2)


if __name__ == "__main__":
    main()
