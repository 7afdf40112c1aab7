"""The worker-process primitive: SIGINT ignored, death with the parent, prompt termination."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from lmds._parallel import Interrupted, WorkerPool, error_record, interrupt_handlers, map_ordered
from lmds.exceptions import InvalidInputError, WorkerError


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_map_ordered_keeps_the_order_and_reports_errors():
    assert [v for _, v in map_ordered(math.sqrt, [9.0, 4.0, 1.0, 16.0], 2)] == [3, 2, 1, 4]
    with pytest.raises(RuntimeError, match="ValueError: math domain error") as info:
        list(map_ordered(math.sqrt, [1.0, -1.0], 2))
    assert isinstance(info.value, WorkerError)  # the library's error, still a RuntimeError


def test_pool_arguments_are_checked():
    with pytest.raises(InvalidInputError, match="workers must be >= 1"):
        WorkerPool(0)
    with pytest.raises(InvalidInputError, match="timeout must be > 0"):
        WorkerPool(1, timeout=0.0)


def test_errors_come_back_as_records_and_the_pool_goes_on():
    with WorkerPool(2) as pool:
        outs = sorted(pool.run(math.sqrt, [4.0, -1.0, 9.0]), key=lambda o: o.index)
    assert [o.status for o in outs] == ["ok", "error", "ok"]
    assert outs[1].value["type"] == "ValueError" and outs[1].value["traceback"]


def test_a_call_over_the_time_limit_is_killed_and_the_worker_replaced():
    t0 = time.monotonic()
    with WorkerPool(1, timeout=0.5) as pool:
        outs = list(pool.run(time.sleep, [30, 0]))
    assert time.monotonic() - t0 < 15
    assert [o.status for o in outs] == ["timeout", "ok"]
    assert outs[0].value["type"] == "TimeoutError"


def test_error_record_has_type_message_and_the_last_traceback_lines():
    try:
        raise KeyError("missing thing")
    except KeyError as exc:
        rec = error_record(exc, lines=3)
    assert rec["type"] == "KeyError" and "missing thing" in rec["message"]
    assert len(rec["traceback"]) == 3 and rec["traceback"][-1].startswith("KeyError")


def test_interrupt_handlers_turn_sigterm_into_interrupted_once():
    with pytest.raises(Interrupted) as exc, interrupt_handlers():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    assert exc.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # put back


DRIVER = textwrap.dedent(
    """
    import sys, time
    from lmds._parallel import WorkerPool
    import threading
    pool = WorkerPool(2)
    # One quick call per worker first: once it returns, each worker has run worker_init
    # (a worker killed with its parent while still importing exits by its getppid check
    # when the import ends, which takes seconds on a loaded machine).
    for _ in pool.run(time.sleep, [0, 0]):
        pass
    def report():
        time.sleep(0.3)
        print(" ".join(str(w.proc.pid) for w in pool._workers), flush=True)
    threading.Thread(target=report, daemon=True).start()
    for _ in pool.run(time.sleep, [60, 60, 60]):
        pass
    """
)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux")
def test_workers_ignore_sigint_and_die_with_a_killed_parent():
    proc = subprocess.Popen(
        [sys.executable, "-c", DRIVER], stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert len(pids) == 2 and all(_alive(p) for p in pids)
        for p in pids:
            os.kill(p, signal.SIGINT)  # ignored by the workers
        time.sleep(0.5)
        assert all(_alive(p) for p in pids)
        proc.kill()  # SIGKILL: the driver cannot clean up
        proc.wait(timeout=5)
        deadline = time.monotonic() + 5
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(p) for p in pids), "a worker outlived its parent"
    finally:
        proc.kill()
        proc.wait()


def test_an_interrupt_swallowed_by_a_finalizer_is_raised_at_the_next_check(monkeypatch):
    """A signal handled inside ``__del__`` loses its exception: it is not printed
    ("Exception ignored in ..."), :func:`raise_pending_interrupt` raises it at the next
    check, and nothing is pending once the handlers' block has ended. Other exceptions
    lost in a finalizer still reach the previous hook."""
    import gc
    import signal as _signal
    import sys

    from lmds._parallel import Interrupted, interrupt_handlers, raise_pending_interrupt

    seen: list[type] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(u.exc_type))

    class Swallows:
        def __del__(self):
            _signal.raise_signal(_signal.SIGTERM)

    class Fails:
        def __del__(self):
            raise KeyError("lost")

    with interrupt_handlers():
        raise_pending_interrupt()  # nothing pending: no error
        obj = Fails()
        del obj
        gc.collect()
        assert seen == [KeyError]
        obj = Swallows()
        del obj
        gc.collect()
        assert seen == [KeyError]  # the interrupt is not reported as lost
        with pytest.raises(Interrupted) as info:
            raise_pending_interrupt()
        assert info.value.signum == _signal.SIGTERM
    raise_pending_interrupt()  # cleared with the block
    assert sys.unraisablehook is not None and sys.unraisablehook.__name__ == "<lambda>"
