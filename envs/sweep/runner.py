"""Running a sweep: skip what the store holds, run the rest on a backend, record each run.

:func:`run_sweep` writes each run's record as soon as it comes back, so an interruption
(:class:`lmds._parallel.Interrupted`, from the first SIGINT or SIGTERM) loses only the
runs in flight; the backend is closed (its workers ended) on the way out, whatever ended
the loop.

Several drivers may share one store (:mod:`envs.sweep.claims`): a driver claims each run
just before it dispatches it, skips runs another live driver has claimed, checks the
store again right after claiming (another driver may have finished the run meanwhile),
and removes the claim once the record is written. When only runs claimed by other live
drivers are left, it waits for them (polling the store and their claims) so that its
summary is complete, and takes over any whose claim goes stale.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from envs.exceptions import StoreError
from envs.sweep.backends import Backend
from envs.sweep.claims import DEFAULT_STALE_S, Claims, Holder, os_reason
from envs.sweep.spec import Job
from envs.sweep.store import Store, run_key
from lmds._parallel import Interrupted, Outcome

__all__ = ["Progress", "SweepRun", "run_sweep", "select"]


@dataclass
class SweepRun:
    """Counts of one invocation.

    Attributes:
        total: runs in the plan.
        skipped: runs already in the store (not computed again).
        done: runs computed and recorded now by this driver (``ok`` or failed).
        failed: of those, the ones recorded as ``error`` or ``timeout``.
        others: runs recorded meanwhile by other drivers sharing the store.
        remaining: runs neither stored before nor recorded now (non-zero after an
            interruption).
        interrupted: the signal number that stopped the sweep, or None.
        wall_s: wall time of this invocation [s].
    """

    total: int
    skipped: int
    done: int = 0
    failed: int = 0
    others: int = 0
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
        self.others = 0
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
            ets = value.get("episodes_to_convergence")
            tail = (
                f"ok: converged {'yes' if value.get('converged') else 'no'}, "
                f"solved {'yes' if value.get('solved') else 'no'}, "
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

    def other(self) -> None:
        """Count a run that another driver recorded (the bar moves; no line is printed)."""
        self.others += 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=self.failed, skipped=self.skipped, others=self.others)

    def close(self) -> None:
        """Close the bar (if any)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _stored_since(
    store: Store, job: Job, key: str, since: float, *, redo: bool, retry_failed: bool
) -> bool:
    """Whether the run's record is in the store as this invocation counts it done: any
    record (``redo``: one written since ``since`` [unix s]; ``retry_failed``: ``ok``, or
    a failure written since ``since``)."""
    path = store.path(job, key)
    doc = store.read(path)
    if doc is None or doc["run_key"] != key:
        return False
    if redo or (retry_failed and doc["run_status"] != "ok"):
        try:
            return path.stat().st_mtime >= since
        except OSError:
            return False
    return True


def _write(store: Store, job: Job, key: str, res: Outcome) -> None:
    try:
        store.write(job, key, res.status, res.value, res.wall_s)
    except OSError as exc:
        raise StoreError(
            f"cannot write the record {store.path(job, key)}: {os_reason(exc)}"
        ) from exc


def _waiting_line(holders: list[Holder], stale_s: float) -> str:
    who = sorted({h.describe() for h in holders})
    shown = ", ".join(who[:3]) + (f" and {len(who) - 3} more" if len(who) > 3 else "")
    return (
        f"waiting for {len(holders)} run(s) claimed by another driver ({shown}); a claim "
        f"not refreshed for {stale_s:g} s is taken over"
    )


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
    stale_claim_s: float = DEFAULT_STALE_S,
    poll_s: float | None = None,
) -> SweepRun:
    """Compute the runs the store lacks, recording each as it finishes.

    Other drivers may work on the same store at the same time (see the module doc): each
    run is computed by one of them, and this call returns when every run of the plan is
    recorded, by this driver or another.

    Args:
        jobs: the plan (:func:`envs.sweep.spec.plan`).
        store: the result store (checked for writability before the first run).
        backend: where the runs execute; closed on return.
        redo: compute every run again (runs recorded by another driver after this call
            started count as done).
        retry_failed: compute the runs stored as failed again (likewise).
        timeout: per-run time limit [s], or None.
        fn: the function run per job (default :func:`envs.sweep.job.execute`).
        progress: show progress on stderr.
        announce: called with one line describing the work before it starts, and with
            a line when the driver waits for runs claimed by other drivers.
        stale_claim_s: a claim not refreshed for this long [s] is taken over
            (:data:`envs.sweep.claims.DEFAULT_STALE_S`).
        poll_s: how often the store is looked at while waiting for other drivers [s]
            (default: a quarter of ``stale_claim_s``, at most 1 s).

    Returns:
        The counts; ``interrupted`` is set (and nothing raised) when SIGINT or SIGTERM
        stopped the sweep.

    Raises:
        StoreError: a record or a claim could not be written (full disk, read-only
            store); the runs in flight are ended, this driver's claims released (where
            the file system lets them be removed) and no file is left half-written.
    """
    from envs.sweep.job import execute

    store.check()
    since = time.time()
    claims = Claims(store.root, stale_claim_s)
    poll = min(1.0, claims.stale_s / 4.0) if poll_s is None else poll_s
    keys, todo = select(jobs, store, redo=redo, retry_failed=retry_failed)
    out = SweepRun(total=len(jobs), skipped=len(jobs) - len(todo), keys=keys)
    if announce is not None:
        announce(
            f"{len(jobs)} run(s): {out.skipped} stored, {len(todo)} to compute on "
            f"{backend.name} ({backend.workers} worker(s))"
        )
    stems = {i: store.path(jobs[i], keys[i]).stem for i in todo}
    settled: set[int] = set()  # recorded now, by this driver or another

    def done_elsewhere(i: int) -> bool:
        return _stored_since(store, jobs[i], keys[i], since, redo=redo, retry_failed=retry_failed)

    def feed(left: list[int], taken: list[int]) -> Iterator[dict[str, Any]]:
        for i in left:
            if not claims.acquire(stems[i]):
                continue  # a live driver computes it
            if done_elsewhere(i):  # finished by another driver before we claimed it
                claims.release(stems[i])
                settled.add(i)
                out.others += 1
                if bar is not None:
                    bar.other()
                continue
            taken.append(i)
            yield jobs[i].to_dict()

    bar = Progress(len(todo), out.skipped) if progress else None
    t0 = time.perf_counter()
    error: StoreError | None = None
    announced = -1
    try:
        claims.start()
        with backend:
            left = list(todo)
            while left:
                taken: list[int] = []
                for res in backend.run(fn or execute, feed(left, taken), timeout=timeout):
                    i = taken[res.index]
                    _write(store, jobs[i], keys[i], res)
                    claims.release(stems[i])
                    settled.add(i)
                    out.done += 1
                    out.failed += res.status != "ok"
                    if bar is not None:
                        bar.update(jobs[i], res.status, res.value, res.wall_s)
                left = [i for i in left if i not in settled]
                holders: list[Holder] = []
                for i in left:
                    if done_elsewhere(i):
                        settled.add(i)
                        out.others += 1
                        if bar is not None:
                            bar.other()
                    elif (h := claims.holder(stems[i])) is not None:
                        holders.append(h)
                left = [i for i in left if i not in settled]
                if left and len(holders) == len(left):  # all held by live drivers: wait
                    if announce is not None and len(holders) != announced:
                        announce(_waiting_line(holders, claims.stale_s))
                    announced = len(holders)
                    time.sleep(poll)
                elif left and not taken:  # free ones, but others were quicker: look again
                    time.sleep(poll)
    except KeyboardInterrupt as exc:  # Interrupted: SIGINT or SIGTERM
        out.interrupted = exc.signum if isinstance(exc, Interrupted) else 2
    except StoreError as exc:
        error = exc
    finally:
        claims.close()
        if bar is not None:
            bar.close()
        out.wall_s = time.perf_counter() - t0
        out.remaining = len(todo) - out.done - out.others
    if error is not None:
        if claims.unreleased:
            raise StoreError(
                f"{error}; {len(claims.unreleased)} claim file(s) could not be removed "
                f"(e.g. {claims.unreleased[0]}): they are taken over after "
                f"{claims.stale_s:g} s, or at once by a driver on this machine"
            ) from error.__cause__
        raise error
    return out
