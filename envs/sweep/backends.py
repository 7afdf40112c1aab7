"""Where a sweep's runs execute: a local process pool or a Ray cluster, behind one interface.

A backend's :meth:`~Backend.run` takes a module-level function and its arguments and
yields :class:`lmds._parallel.Outcome` s (index, ``ok``/``error``/``timeout``, value, wall
time) as the calls finish; only the driver sees them (and writes the store). Calls are
dispatched lazily, at most one per free CPU, so stopping the iteration schedules nothing
more; :meth:`~Backend.close` ends whatever still runs.

Before ``ray.init`` connects to a running cluster, its address is probed with a TCP
connect of at most :data:`RAY_CONNECT_TIMEOUT_S` per resolved address: ``ray.init`` has
no time limit of its own and retries an address where nothing answers for many minutes
(20 attempts of about 40 s each in Ray 2.61, printing warnings each time).
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from envs.exceptions import ConfigError
from lmds._parallel import Outcome, WorkerPool, error_record

__all__ = [
    "BACKENDS",
    "RAY_CONNECT_TIMEOUT_S",
    "Backend",
    "InlineBackend",
    "LocalBackend",
    "RayBackend",
    "make_backend",
    "probe_ray",
]

BACKENDS = ("local", "ray")
RAY_CONNECT_TIMEOUT_S = 5.0
"""How long the probe of a Ray address waits for a TCP connection [s] (per address the
host name resolves to)."""
RAY_CLIENT_PORT = 10001
"""The Ray client server's default port (``ray://host`` without a port)."""
RAY_GCS_PORT = 6379
"""The Ray head's default GCS port (``host`` without a port)."""


class Backend:
    """The interface: ``run(fn, args, timeout=...)`` yields outcomes; ``close()`` ends all."""

    name = "backend"
    workers = 1

    def run(
        self, fn: Callable[[Any], Any], args: Iterable[Any], *, timeout: float | None = None
    ) -> Iterator[Outcome]:  # pragma: no cover - interface
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - interface
        """End every call still running."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class LocalBackend(Backend):
    """Spawned worker processes on this machine (:class:`lmds._parallel.WorkerPool`).

    Args:
        workers: number of processes.
    """

    name = "local"

    def __init__(self, workers: int = 2) -> None:
        self.workers = workers
        self._pool: WorkerPool | None = None

    def run(
        self, fn: Callable[[Any], Any], args: Iterable[Any], *, timeout: float | None = None
    ) -> Iterator[Outcome]:
        self.close()
        self._pool = WorkerPool(self.workers, timeout)
        try:
            yield from self._pool.run(fn, args)
        finally:
            self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool = None


class InlineBackend(Backend):
    """The runs one by one in this process, each with a run hook (e.g. a recording).

    Args:
        hook: the :class:`envs.teaching.hooks.RunHook` passed to every run.
    """

    name = "inline"

    def __init__(self, hook: Any = None) -> None:
        self.hook = hook

    def run(
        self, fn: Callable[[Any], Any], args: Iterable[Any], *, timeout: float | None = None
    ) -> Iterator[Outcome]:
        from envs.sweep.job import execute

        if timeout is not None:
            raise ConfigError("a run time limit needs worker processes (local or ray)")
        for index, arg in enumerate(args):
            t0 = time.perf_counter()
            try:
                if fn is execute:
                    value = execute(arg, hook=self.hook)
                else:
                    value = fn(arg)
                status = "ok"
            except Exception as exc:
                status, value = "error", error_record(exc)
            yield Outcome(index, status, value, time.perf_counter() - t0)

    def close(self) -> None:
        pass


def _guarded(fn: Callable[[Any], Any], arg: Any) -> tuple[str, Any]:
    try:
        return "ok", fn(arg)
    except Exception as exc:
        return "error", error_record(exc)


def _ray_endpoint(address: str) -> tuple[str, int] | None:
    """The host and port ``ray.init(address=...)`` connects to first; None when there is
    nothing to probe (``auto`` with the address in a form Ray resolves itself)."""
    if address.startswith("ray://"):
        hostport, default = address[len("ray://") :].split("/", 1)[0], RAY_CLIENT_PORT
    else:
        default = RAY_GCS_PORT
        try:  # what Ray itself makes of the address (auto: RAY_ADDRESS or the last `ray start`)
            from ray._private.services import canonicalize_bootstrap_address

            hostport = canonicalize_bootstrap_address(address) or ""
        except ConnectionError as exc:  # auto, and no cluster found
            raise ConfigError(f"cannot reach Ray at {address}: {exc}") from exc
        except Exception:  # a private helper of Ray: fall back to the address as given
            hostport = "" if address == "auto" else address
    if not hostport:
        return None
    host, sep, port = hostport.rpartition(":")
    if not sep or "]" in port:  # no port (an IPv6 literal in brackets has colons inside)
        host, port = hostport, str(default)
    host = host.strip("[]")
    try:
        number = int(port)
    except ValueError:
        raise ConfigError(
            f"--address {address!r}: expected auto, host:port or ray://host:port"
        ) from None
    if not host or not 0 < number < 65536:
        raise ConfigError(f"--address {address!r}: expected auto, host:port or ray://host:port")
    return host, number


def probe_ray(address: str, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Check that something answers at a Ray address before ``ray.init`` is asked.

    Args:
        address: ``auto``, ``host:port`` (a head's GCS) or ``ray://host:port`` (Ray client).
        timeout_s: the TCP connect timeout per resolved address [s].

    Raises:
        ConfigError: nothing answers (connection refused, no route, unknown host, or no
            answer within ``timeout_s``); the message names the address probed.
    """
    endpoint = _ray_endpoint(address)
    if endpoint is None:
        return
    host, port = endpoint
    where = f"{host}:{port}"
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except TimeoutError:
        raise ConfigError(
            f"Ray at {address} does not answer: no connection to {where} within "
            f"{timeout_s:g} s; is the cluster up (`ray status` on its head)?"
        ) from None
    except OSError as exc:
        raise ConfigError(
            f"Ray at {address} does not answer: {where}: {exc.strerror or exc}; is the "
            "cluster up (`ray status` on its head)?"
        ) from None


class RayBackend(Backend):
    """Ray tasks, one CPU each, on a local Ray instance or an existing cluster.

    Args:
        address: ``None`` starts a local instance with ``workers`` CPUs; ``"auto"``,
            ``"host:port"`` or ``"ray://host:port"`` connects to a running cluster (its
            CPUs set the width), after :func:`probe_ray` found it answering.
        workers: CPUs of the local instance.
    """

    name = "ray"

    def __init__(self, address: str | None = None, workers: int = 2) -> None:
        try:
            import ray
        except ImportError as exc:
            raise ConfigError('the ray backend needs Ray: pip install "lmds-bench[ray]"') from exc
        self._ray = ray
        self.address = address
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": "ERROR",
            }
            if address is None:
                kwargs["num_cpus"] = workers
            else:
                probe_ray(address)
                kwargs["address"] = address
            try:
                ray.init(**kwargs)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise ConfigError(
                    f"cannot start or reach Ray at {address or 'local'}: {exc}"
                ) from exc
            self._owned = True
        else:
            self._owned = False
        self.workers = max(1, int(ray.cluster_resources().get("CPU", workers)))
        self._pending: dict[Any, tuple[int, float]] = {}

    def run(
        self, fn: Callable[[Any], Any], args: Iterable[Any], *, timeout: float | None = None
    ) -> Iterator[Outcome]:
        ray = self._ray
        remote = ray.remote(num_cpus=1, max_retries=0)(_guarded)
        pending = self._pending
        items = iter(enumerate(args))
        exhausted = False
        try:
            while True:
                while not exhausted and len(pending) < self.workers:
                    item = next(items, None)
                    if item is None:
                        exhausted = True
                        break
                    pending[remote.remote(fn, item[1])] = (item[0], time.monotonic())
                if not pending:
                    return
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
                now = time.monotonic()
                for ref in ready:
                    index, t0 = pending.pop(ref)
                    try:
                        status, value = ray.get(ref)
                    except Exception as exc:  # the worker died, the task was cancelled
                        status, value = "error", error_record(exc)
                    yield Outcome(index, status, value, now - t0)
                if timeout is not None:
                    for ref, (index, t0) in list(pending.items()):
                        if now - t0 >= timeout:
                            ray.cancel(ref, force=True)
                            del pending[ref]
                            err = TimeoutError(f"run exceeded the time limit of {timeout:g} s")
                            yield Outcome(index, "timeout", error_record(err), now - t0)
        finally:
            self._cancel()

    def _cancel(self) -> None:
        for ref in list(self._pending):
            try:
                self._ray.cancel(ref, force=True)
            except Exception:  # already finished
                pass
        self._pending.clear()

    def close(self) -> None:
        self._cancel()
        if self._owned and self._ray.is_initialized():
            self._ray.shutdown()
            self._owned = False


def make_backend(name: str, *, workers: int = 2, address: str | None = None) -> Backend:
    """A backend by name (``local`` or ``ray``).

    Raises:
        ConfigError: an unknown name, ``--address`` with ``local``, workers < 1, or Ray
            missing or unreachable.
    """
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if name == "local":
        if address is not None:
            raise ConfigError("--address is for --backend ray")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(address, workers)
    raise ConfigError(f"unknown backend {name!r}; valid: {', '.join(BACKENDS)}")
