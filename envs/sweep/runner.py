"""Running a sweep: skip what the store holds, run the rest on a backend, record each run.

:func:`run_sweep` writes each run's record as soon as it comes back, so an interruption
(:class:`lmds._parallel.Interrupted`, from the first SIGINT or SIGTERM) loses only the
runs in flight; the backend is closed (its workers ended) on the way out, whatever ended
the loop.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from envs.sweep.backends import Backend
from envs.sweep.spec import Job
from envs.sweep.store import Store, run_key
from lmds._parallel import Interrupted

__all__ = ["Progress", "SweepRun", "run_sweep", "select"]


@dataclass
class SweepRun:
    """Counts of one invocation.

    Attributes:
        total: runs in the plan.
        skipped: runs already in the store (not computed again).
        done: runs computed and recorded now (``ok`` or failed).
        failed: of those, the ones recorded as ``error`` or ``timeout``.
        remaining: runs neither stored before nor recorded now (non-zero after an
            interruption).
        interrupted: the signal number that stopped the sweep, or None.
        wall_s: wall time of this invocation [s].
    """

    total: int
    skipped: int
    done: int = 0
    failed: int = 0
    remaining: int = 0
    interrupted: int | None = None
    wall_s: float = 0.0
    keys: list[str] = field(default_factory=list)


def select(
    jobs: list[Job], store: Store, *, redo: bool = False, retry_failed: bool = False
) -> tuple[list[str], list[int]]:
    """The jobs' keys and the indices of the jobs to compute.

    Stored runs are skipped; ``redo`` computes every run again, ``retry_failed`` the ones
    stored as ``error`` or ``timeout``.
    """
    keys = [run_key(j) for j in jobs]
    todo = []
    for i, (job, key) in enumerate(zip(jobs, keys, strict=True)):
        status = None if redo else store.status(job, key)
        if status is None or (retry_failed and status != "ok"):
            todo.append(i)
    return keys, todo


class Progress:
    """A tqdm bar on a terminal (done/total, failed, skipped, elapsed, ETA); plain lines
    otherwise, one per finished run.

    Args:
        total: runs to compute now.
        skipped: runs skipped (already stored).
        stream: where to write (default stderr).
    """

    def __init__(self, total: int, skipped: int, stream: Any = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.total, self.skipped, self.done, self.failed = total, skipped, 0, 0
        self.t0 = time.perf_counter()
        self.bar = None
        isatty = getattr(self.stream, "isatty", None)
        if isatty is not None and isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=self.stream, unit="run", dynamic_ncols=True)
            self.bar.set_postfix(failed=0, skipped=skipped)

    def update(self, job: Job, status: str, value: Any, wall_s: float) -> None:
        """Count one finished run (and print its line when not on a terminal)."""
        self.done += 1
        self.failed += status != "ok"
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=self.failed, skipped=self.skipped)
            return
        what = f"{job.task} {job.arm} {job.teacher} seed {job.seed}"
        if job.learner:
            what += f" learner {job.learner}"
        if status == "ok":
            ets = value.get("episodes_to_success")
            tail = (
                f"ok: success {'yes' if value.get('success') else 'no'}, "
                f"episodes {'-' if ets is None else ets}, "
                f"eval {value.get('evaluation_success_rate', 0.0):.0%}"
            )
        else:
            tail = f"{status}: {value['type']}: {value['message']}"
        elapsed = time.perf_counter() - self.t0
        print(
            f"  [{self.done}/{self.total}] {elapsed:6.1f} s  {what}  {tail} ({wall_s:.1f} s)",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        """Close the bar (if any)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def run_sweep(
    jobs: list[Job],
    store: Store,
    backend: Backend,
    *,
    redo: bool = False,
    retry_failed: bool = False,
    timeout: float | None = None,
    fn: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
    progress: bool = True,
    announce: Callable[[str], Any] | None = None,
) -> SweepRun:
    """Compute the runs the store lacks, recording each as it finishes.

    Args:
        jobs: the plan (:func:`envs.sweep.spec.plan`).
        store: the result store (checked for writability before the first run).
        backend: where the runs execute; closed on return.
        redo: compute every run again.
        retry_failed: compute the runs stored as failed again.
        timeout: per-run time limit [s], or None.
        fn: the function run per job (default :func:`envs.sweep.job.execute`).
        progress: show progress on stderr.
        announce: called with one line describing the work before it starts.

    Returns:
        The counts; ``interrupted`` is set (and nothing raised) when SIGINT or SIGTERM
        stopped the sweep.
    """
    from envs.sweep.job import execute

    store.check()
    keys, todo = select(jobs, store, redo=redo, retry_failed=retry_failed)
    out = SweepRun(total=len(jobs), skipped=len(jobs) - len(todo), keys=keys)
    if announce is not None:
        announce(
            f"{len(jobs)} run(s): {out.skipped} stored, {len(todo)} to compute on "
            f"{backend.name} ({backend.workers} worker(s))"
        )
    bar = Progress(len(todo), out.skipped) if progress else None
    t0 = time.perf_counter()
    try:
        with backend:
            for res in backend.run(
                fn or execute, [jobs[i].to_dict() for i in todo], timeout=timeout
            ):
                i = todo[res.index]
                store.write(jobs[i], keys[i], res.status, res.value, res.wall_s)
                out.done += 1
                out.failed += res.status != "ok"
                if bar is not None:
                    bar.update(jobs[i], res.status, res.value, res.wall_s)
    except KeyboardInterrupt as exc:  # Interrupted: SIGINT or SIGTERM
        out.interrupted = exc.signum if isinstance(exc, Interrupted) else 2
    finally:
        if bar is not None:
            bar.close()
        out.wall_s = time.perf_counter() - t0
        out.remaining = len(todo) - out.done
    return out
