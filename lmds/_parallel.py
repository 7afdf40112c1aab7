"""Worker processes that stop when asked and never outlive their parent.

One primitive for every process pool of the project (the LASA benchmark here, the
sweeps of ``envs.sweep``):

- each worker ignores SIGINT and SIGTERM (a Ctrl-C in the terminal reaches the whole
  process group; only the parent decides what stops, and ends workers with SIGKILL)
  and, on Linux, asks the kernel to kill it when its parent dies
  (``prctl(PR_SET_PDEATHSIG, SIGKILL)``), so no worker survives a driver ended by any
  signal, SIGKILL included;
- :class:`WorkerPool` runs picklable calls on persistent spawned workers, one call per
  worker at a time, each with an optional time limit after which that worker is killed
  and replaced; :meth:`WorkerPool.terminate` ends every worker at once;
- :func:`interrupt_handlers` turns the first SIGINT or SIGTERM into :class:`Interrupted`
  in the main thread and ignores the ones that follow while the caller cleans up.

Only the standard library is used (and :mod:`lmds.exceptions` for the errors).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from lmds.exceptions import InvalidInputError, WorkerError

__all__ = [
    "Interrupted",
    "Outcome",
    "WorkerPool",
    "error_record",
    "interrupt_handlers",
    "map_ordered",
    "raise_pending_interrupt",
    "worker_init",
]

_PR_SET_PDEATHSIG = 1
# Workers leave both to the driver (which ends them with SIGKILL): a Ctrl-C or a SIGTERM
# sent to the whole process group must not kill a worker in the middle of a call.
_WORKER_IGNORES = (signal.SIGINT, signal.SIGTERM)
TRACEBACK_LINES = 12


class Interrupted(KeyboardInterrupt):
    """The process was asked to stop (SIGINT or SIGTERM); ``signum`` says which."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def _signals_held_for_children() -> Iterator[None]:
    """Start processes inside this block: they begin life with SIGINT and SIGTERM ignored
    (ignored dispositions survive fork and exec; :func:`worker_init` keeps them so), so a
    signal during their start-up cannot kill them. A signal that reaches this process
    meanwhile is held (blocked) and delivered to the restored handler on exit.

    Dispositions can be changed in the main thread only; elsewhere the children are
    protected from :func:`worker_init` on.
    """
    import threading

    sigs = set(_WORKER_IGNORES)
    main = threading.current_thread() is threading.main_thread()
    signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in sigs} if main else {}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, sigs)


def worker_init(parent_pid: int | None = None) -> None:
    """Prepare a worker process: ignore SIGINT and SIGTERM, die with the parent (Linux).

    Args:
        parent_pid: the parent's pid; when given and the parent is already gone (it died
            between the fork and this call), the worker exits at once.
    """
    for s in _WORKER_IGNORES:
        signal.signal(s, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _WORKER_IGNORES)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - exotic libc
            pass
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)


def error_record(exc: BaseException, lines: int = TRACEBACK_LINES) -> dict[str, Any]:
    """A JSON-able description of an exception: type, message, the last traceback lines."""
    tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
    text = "".join(tb).rstrip().splitlines()
    return {
        "type": type(exc).__qualname__,
        "message": str(exc),
        "traceback": text[-lines:],
    }


@contextlib.contextmanager
def interrupt_handlers(signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Raise :class:`Interrupted` on the first of ``signals``; ignore the rest meanwhile.

    Only in the main thread (elsewhere this does nothing). The previous handlers are put
    back on exit.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in signals}

    def handler(signum: int, _frame: Any) -> None:
        for s in signals:  # a second Ctrl-C must not break the clean-up
            signal.signal(s, signal.SIG_IGN)
        _PENDING.append(signum)  # in case the raise below is swallowed
        raise Interrupted(signum)

    previous_hook = sys.unraisablehook

    def quiet_hook(unraisable: Any) -> None:
        # A handler's exception raised inside a finalizer or a C callback (numba's
        # compiler and cache loader run both) cannot propagate; Python would print it
        # as "Exception ignored in ...". It is recorded in _PENDING and raised at the
        # next raise_pending_interrupt(), so it is not printed.
        if isinstance(unraisable.exc_value, Interrupted):
            return
        previous_hook(unraisable)

    for s in signals:
        signal.signal(s, handler)
    sys.unraisablehook = quiet_hook
    try:
        yield
    finally:
        _PENDING.clear()
        sys.unraisablehook = previous_hook
        for s, h in previous.items():
            signal.signal(s, h)


_PENDING: list[int] = []
"""Signals :func:`interrupt_handlers` has received; cleared when its block ends."""


def raise_pending_interrupt() -> None:
    """Raise :class:`Interrupted` if a signal arrived whose exception was swallowed.

    Python runs a signal handler at the next safe point of the main thread, which may be
    inside a finalizer (``__del__``): there the handler's exception is printed as
    "Exception ignored" and lost (numba's compiler runs many finalizers). Long loops call
    this at each step, so such a stop request still takes effect.
    """
    if _PENDING:
        raise Interrupted(_PENDING[0])


def _serve(conn: Connection, parent_pid: int) -> None:
    worker_init(parent_pid)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        tag, fn, arg = msg
        conn.send((tag, "started", None))  # the time limit counts from here
        try:
            reply = (tag, "ok", fn(arg))
        except Exception as exc:
            reply = (tag, "error", error_record(exc))
        try:
            conn.send(reply)
        except Exception as exc:  # e.g. the result does not pickle
            conn.send((tag, "error", error_record(exc)))


@dataclass
class Outcome:
    """What became of one call.

    Attributes:
        index: the call's position in the submitted sequence.
        status: ``"ok"`` (``value`` is the return value), ``"error"`` (``value`` is an
            :func:`error_record`), or ``"timeout"`` (``value`` is an error record too).
        value: see ``status``.
        wall_s: wall time from the start of the call in the worker to the answer [s].
    """

    index: int
    status: str
    value: Any
    wall_s: float


class _Worker:
    def __init__(self, ctx: Any) -> None:
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_serve, args=(child, os.getpid()), daemon=True)
        with _signals_held_for_children():
            self.proc.start()
        child.close()
        self.task: int | None = None
        self.started = 0.0
        self.running = False  # the worker has started the call (its clock runs)

    def kill(self) -> None:
        with contextlib.suppress(Exception):
            self.proc.kill()
        self.proc.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.conn.close()


class WorkerPool:
    """Persistent spawned worker processes, one call at a time each.

    Args:
        workers: number of processes (>= 1).
        timeout: time limit of one call [s], or None; a call over it is ended by killing
            its worker (a new one takes its place) and reported as ``"timeout"``.

    Use as a context manager: leaving it (normally or by an exception, an
    :class:`Interrupted` included) ends every worker.
    """

    def __init__(self, workers: int, timeout: float | None = None) -> None:
        if workers < 1:
            raise InvalidInputError(f"workers must be >= 1, got {workers}")
        if timeout is not None and not timeout > 0:
            raise InvalidInputError(f"timeout must be > 0 seconds or None, got {timeout}")
        self._ctx = multiprocessing.get_context("spawn")
        self.timeout = timeout
        self._n = workers
        self._workers: list[_Worker] = []

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.terminate()

    def terminate(self) -> None:
        """End every worker now (SIGKILL: the workers ignore SIGTERM); idempotent."""
        workers, self._workers = self._workers, []
        for w in workers:
            with contextlib.suppress(Exception):
                w.proc.kill()
        for w in workers:
            w.kill()

    def run(
        self,
        fn: Callable[[Any], Any],
        args: Iterable[Any],
        *,
        should_stop: Callable[[], bool] | None = None,
    ) -> Iterator[Outcome]:
        """Call ``fn(arg)`` for each arg in the workers; yield outcomes as they finish.

        ``fn`` must be a picklable (module-level) function. Exceptions raised by ``fn``
        come back as ``"error"`` outcomes, they do not stop the other calls. Calls are
        dispatched lazily, so a caller that stops iterating (or ``should_stop()``
        returning True) schedules nothing more.
        """
        pending = iter(enumerate(args))
        exhausted = False
        while True:
            idle = [w for w in self._workers if w.task is None]
            while not exhausted and (idle or len(self._workers) < self._n):
                if should_stop is not None and should_stop():
                    exhausted = True
                    break
                item = next(pending, None)
                if item is None:
                    exhausted = True
                    break
                w = idle.pop() if idle else self._spawn()
                w.conn.send((item[0], fn, item[1]))
                w.task, w.started, w.running = item[0], time.monotonic(), False
            busy = [w for w in self._workers if w.task is not None]
            if not busy:
                return
            yield from self._collect(busy)

    def _spawn(self) -> _Worker:
        w = _Worker(self._ctx)
        self._workers.append(w)
        return w

    def _collect(self, busy: list[_Worker]) -> Iterator[Outcome]:
        now = time.monotonic()
        wait_s = 0.5
        running = [w for w in busy if w.running]
        if self.timeout is not None and running:
            wait_s = min(wait_s, max(0.0, min(w.started + self.timeout - now for w in running)))
        ready = wait([w.conn for w in busy], timeout=wait_s)
        now = time.monotonic()
        for w in busy:
            index, wall = w.task, now - w.started
            assert index is not None
            if w.conn in ready:
                try:
                    tag, status, value = w.conn.recv()
                except (EOFError, OSError):
                    code = w.proc.exitcode
                    self._replace(w)
                    err = RuntimeError(f"worker process died (exit code {code})")
                    yield Outcome(index, "error", error_record(err), wall)
                    continue
                if status == "started":
                    w.started, w.running = now, True
                    continue
                w.task = None
                yield Outcome(tag, status, value, wall)
            elif w.running and self.timeout is not None and wall >= self.timeout:
                self._replace(w)
                err = TimeoutError(f"run exceeded the time limit of {self.timeout:g} s")
                yield Outcome(index, "timeout", error_record(err), wall)

    def _replace(self, w: _Worker) -> None:
        w.kill()
        self._workers.remove(w)


def map_ordered(
    fn: Callable[[Any], Any], args: Sequence[Any], workers: int
) -> Iterator[tuple[int, Any]]:
    """``(index, fn(arg))`` in the order of ``args``, computed on ``workers`` processes.

    The first exception raised by ``fn`` is raised here again (as a
    :class:`lmds.exceptions.WorkerError`, a ``RuntimeError``, naming the original type and
    message) after the pool is ended.
    """
    buffered: dict[int, Any] = {}
    next_index = 0
    with WorkerPool(workers) as pool:
        for out in pool.run(fn, args):
            if out.status != "ok":
                rec = out.value
                raise WorkerError(
                    f"{rec['type']}: {rec['message']}\n" + "\n".join(rec["traceback"])
                )
            buffered[out.index] = out.value
            while next_index in buffered:
                yield next_index, buffered.pop(next_index)
                next_index += 1


def one_blas_thread() -> contextlib.AbstractContextManager[Any]:
    """One BLAS thread while the context lasts (``threadpoolctl``; a no-op without it).

    The mixture fits (SEDS, LPV-DS) make many tiny matrix products, where BLAS threads
    only contend (ten times slower on a loaded 2-core machine).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # a dependency, but absent after `pip install --no-deps`: slower
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")
