"""Claims: which of several drivers sharing one result store computes which run.

Several drivers (``lmds-bench sweep`` / ``suite`` processes, on one machine or on machines
sharing a disk) may work on one ``--out``. Before a driver computes a run it *claims* it:
it creates ``<record-stem>.claim`` beside the run's record with ``O_CREAT | O_EXCL``,
which is atomic on local and network file systems (of two drivers exactly one creates
the file). The claim holds, as JSON padded to :data:`CLAIM_BYTES` bytes, the driver's
token, host, pid, machine id, the claim time and the time of its last heartbeat (unix
time, seconds). A thread of the driver rewrites the claims of its runs in flight every
``heartbeat_s`` seconds (a quarter of the stale-claim time, at most
:data:`MAX_HEARTBEAT_S`), in place; the claim is removed once the run's record is
written (an error record too), and when the driver stops (an error, Ctrl-C, SIGTERM).

A claim is *stale* when its last heartbeat (the newer of the JSON field and the file's
modification time) is more than ``stale_s`` seconds old, or when it was made on this
machine (same host name, boot and pid namespace) by a process that no longer exists: its
driver died (``kill -9``, a crash, a lost machine). Another driver may then take it over:
it renames the stale claim to a name of its own, checks that what it moved is byte for
byte the claim it judged stale (if not, the claim was refreshed or replaced in between:
it is put back with a hard link, which fails if a newer claim appeared meanwhile),
deletes it and creates its own claim with ``O_EXCL``; of two drivers taking over one
claim at most one wins. Drivers on different machines compare their clocks with the
heartbeats, so their clocks must agree to well under ``stale_s`` (NTP).

Nothing here is needed for correctness of the results (records are written atomically
and a run gives the same record whoever computes it); claims only keep drivers from
computing a run twice. A driver that judged a claim stale while its owner was only slow
for ``stale_s`` computes that run a second time, and its record replaces the first.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from envs.exceptions import ConfigError, StoreError

__all__ = [
    "CLAIM_BYTES",
    "CLAIM_SUFFIX",
    "DEFAULT_STALE_S",
    "MAX_HEARTBEAT_S",
    "MIN_STALE_S",
    "Claims",
    "Holder",
    "check_stale_s",
    "machine_id",
    "os_reason",
]

DEFAULT_STALE_S = 60.0
"""A claim not refreshed for this long [s] belongs to a driver that died (default)."""
MIN_STALE_S = 1.0
"""The shortest stale-claim time accepted [s] (heartbeats come 4 times as often)."""
MAX_HEARTBEAT_S = 10.0
"""The longest interval between two heartbeats of a claim [s]."""
CLAIM_SUFFIX = ".claim"
"""A claim's file is the record's file name with ``.json`` replaced by this."""
CLAIM_BYTES = 512
"""A claim's size [bytes]: the JSON padded with spaces, so a heartbeat overwrites it in
place (no new blocks needed, even on a full disk)."""


def check_stale_s(stale_s: float) -> float:
    """``stale_s`` as a float when it is a valid stale-claim time [s], else ConfigError."""
    if not (isinstance(stale_s, (int, float)) and math.isfinite(stale_s)) or stale_s < MIN_STALE_S:
        raise ConfigError(
            f"--stale-claim must be a number of seconds >= {MIN_STALE_S:g}, got {stale_s}"
        )
    return float(stale_s)


def os_reason(exc: OSError) -> str:
    """An OSError's reason as ``strerror (ENAME)``, e.g. ``No space left on device (ENOSPC)``."""
    if exc.errno is None:
        return str(exc)
    name = errno.errorcode.get(exc.errno, f"errno {exc.errno}")
    return f"{exc.strerror or os.strerror(exc.errno)} ({name})"


def machine_id() -> str | None:
    """This machine and pid namespace: ``host|boot id|pid namespace``, or None where the
    boot id or the namespace cannot be read (then no claim is judged by its pid)."""
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
        pidns = os.readlink("/proc/self/ns/pid")
    except OSError:
        return None
    return f"{socket.gethostname()}|{boot}|{pidns}"


def _pid_alive(pid: int) -> bool:
    if pid <= 0:  # kill(0, ...) would address a process group
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def _parse(raw: bytes) -> dict[str, Any] | None:
    try:
        doc = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None  # being written, torn, or not a claim
    return doc if isinstance(doc, dict) else None


@dataclass(frozen=True)
class Holder:
    """The live driver that holds a claim.

    Attributes:
        host: its host name (None when the claim is not readable yet).
        pid: its process id (None likewise).
        age_s: time since its last heartbeat [s].
    """

    host: str | None
    pid: int | None
    age_s: float

    def describe(self) -> str:
        """``host pid N`` (or ``unknown driver``)."""
        if self.host is None:
            return "unknown driver"
        return f"{self.host} pid {self.pid}"


class Claims:
    """The claims of one driver on one store, with a heartbeat thread.

    Args:
        root: the store's folder.
        stale_s: a claim whose heartbeat is older than this [s] is taken over
            (:func:`check_stale_s`).

    Use as a context manager: entering starts the heartbeat thread, leaving stops it and
    releases every claim still held.
    """

    def __init__(self, root: str | os.PathLike[str], stale_s: float = DEFAULT_STALE_S) -> None:
        self.root = Path(root)
        self.stale_s = check_stale_s(stale_s)
        self.heartbeat_s = min(MAX_HEARTBEAT_S, self.stale_s / 4.0)
        self.token = uuid.uuid4().hex
        self.host = socket.gethostname()
        self.pid = os.getpid()
        self.machine = machine_id()
        self.unreleased: list[Path] = []  # claims that could not be removed [paths]
        self.heartbeat_errors = 0  # heartbeats that failed (OSError)
        self._held: dict[Path, float] = {}  # claim path: claim time [unix s]
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ files
    def path(self, stem: str) -> Path:
        """The claim file of the record ``<stem>.json``."""
        return self.root / f"{stem}{CLAIM_SUFFIX}"

    def held(self) -> list[Path]:
        """The claim files this driver holds now."""
        with self._lock:
            return list(self._held)

    def _doc(self, started: float, now: float) -> bytes:
        doc = {
            "driver": self.token,
            "host": self.host,
            "pid": self.pid,
            "machine": self.machine,
            "started": round(started, 3),
            "heartbeat": round(now, 3),
        }
        text = json.dumps(doc)
        return (text + " " * max(0, CLAIM_BYTES - 1 - len(text)) + "\n").encode()

    @staticmethod
    def _read(path: Path) -> tuple[bytes, os.stat_result] | None:
        """The raw bytes and stat of a claim, or None when there is none."""
        try:
            with open(path, "rb") as fh:
                st = os.fstat(fh.fileno())
                raw = fh.read(4 * CLAIM_BYTES)
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise StoreError(f"cannot read the claim {path}: {os_reason(exc)}") from exc
        return raw, st

    def _last_beat(self, raw: bytes, st: os.stat_result) -> float:
        beat = st.st_mtime
        doc = _parse(raw)
        if doc is not None and isinstance(doc.get("heartbeat"), (int, float)):
            beat = max(beat, float(doc["heartbeat"]))
        return beat

    def _stale(self, raw: bytes, st: os.stat_result, now: float) -> bool:
        if now - self._last_beat(raw, st) > self.stale_s:
            return True
        doc = _parse(raw)
        if doc is None or self.machine is None or doc.get("machine") != self.machine:
            return False
        pid = doc.get("pid")
        return isinstance(pid, int) and doc.get("driver") != self.token and not _pid_alive(pid)

    # ---------------------------------------------------------------- claiming
    def _create(self, path: Path) -> bool:
        now = time.time()
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            return False
        except OSError as exc:
            raise StoreError(f"cannot create the claim {path}: {os_reason(exc)}") from exc
        try:
            data = self._doc(now, now)
            while data:
                data = data[os.write(fd, data) :]
        except OSError as exc:
            os.close(fd)
            with contextlib.suppress(OSError):
                os.unlink(path)
            raise StoreError(f"cannot write the claim {path}: {os_reason(exc)}") from exc
        os.close(fd)
        with self._lock:
            self._held[path] = now
        return True

    def _take_over(self, path: Path, raw: bytes) -> bool:
        """Remove the stale claim ``path`` whose bytes were ``raw``; False when it turned
        out not to be that claim any more (it is put back)."""
        tomb = path.with_name(f"{path.name}.{self.token[:12]}.stale")
        try:
            os.rename(path, tomb)
        except FileNotFoundError:  # released or taken meanwhile: try to create
            return True
        except OSError as exc:
            raise StoreError(f"cannot take over the claim {path}: {os_reason(exc)}") from exc
        try:
            moved = tomb.read_bytes()
        except OSError:
            moved = None
        if moved != raw:  # refreshed or replaced since it was judged stale: put it back
            try:
                os.link(tomb, path)  # fails if a newer claim appeared meanwhile
            except FileExistsError:
                pass
            except OSError:  # no hard links on this file system
                if not path.exists():
                    with contextlib.suppress(OSError):
                        os.rename(tomb, path)
            with contextlib.suppress(OSError):
                os.unlink(tomb)
            return False
        with contextlib.suppress(OSError):
            os.unlink(tomb)
        return True

    def acquire(self, stem: str) -> bool:
        """Claim the run whose record is ``<stem>.json``.

        Returns:
            True when this driver now holds the claim (it was free, or stale and taken
            over); False when a live driver holds it.

        Raises:
            StoreError: the claim could not be created or written (full disk, read-only).
        """
        path = self.path(stem)
        for _ in range(3):
            if self._create(path):
                return True
            seen = self._read(path)
            if seen is None:
                continue  # released meanwhile
            raw, st = seen
            if not self._stale(raw, st, time.time()):
                return False
            if not self._take_over(path, raw):
                return False
        return False

    def holder(self, stem: str) -> Holder | None:
        """The live driver holding the claim of ``<stem>.json``; None when the run is not
        claimed or its claim is stale."""
        seen = self._read(self.path(stem))
        if seen is None:
            return None
        raw, st = seen
        now = time.time()
        if self._stale(raw, st, now):
            return None
        doc = _parse(raw) or {}
        host, pid = doc.get("host"), doc.get("pid")
        return Holder(
            host if isinstance(host, str) else None,
            pid if isinstance(pid, int) else None,
            max(0.0, now - self._last_beat(raw, st)),
        )

    def release(self, stem: str) -> None:
        """Remove this driver's claim of ``<stem>.json`` (if it still holds it).

        A claim that cannot be removed (a read-only store) is listed in ``unreleased``;
        others take it over when it is stale.
        """
        path = self.path(stem)
        with self._lock:
            held = self._held.pop(path, None)
        if held is None:
            return
        try:
            seen = self._read(path)
        except StoreError:
            seen = None
        doc = _parse(seen[0]) if seen is not None else None
        if doc is None or doc.get("driver") != self.token:
            return  # taken over by another driver (it was judged stale)
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass
        except OSError:
            self.unreleased.append(path)

    def release_all(self) -> None:
        """Release every claim still held."""
        for path in self.held():
            self.release(path.name[: -len(CLAIM_SUFFIX)])

    # --------------------------------------------------------------- heartbeat
    def beat(self) -> None:
        """Refresh the heartbeat of every claim held (in place); claims found to belong
        to another driver now are dropped from the held ones."""
        now = time.time()
        with self._lock:
            items = list(self._held.items())
        for path, started in items:
            try:
                fd = os.open(path, os.O_RDWR)
            except FileNotFoundError:  # being taken over (or put back): next time
                continue
            except OSError:
                self.heartbeat_errors += 1
                continue
            try:
                doc = _parse(os.pread(fd, 4 * CLAIM_BYTES, 0))
                if doc is None or doc.get("driver") != self.token:
                    with self._lock:  # another driver took it over
                        self._held.pop(path, None)
                    continue
                os.pwrite(fd, self._doc(started, now), 0)
            except OSError:
                self.heartbeat_errors += 1
            finally:
                os.close(fd)

    def _loop(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            self.beat()

    def start(self) -> None:
        """Start the heartbeat thread (a daemon: it never keeps the process alive)."""
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(
                target=self._loop, name="lmds-bench-claims", daemon=True
            )
            self._thread.start()

    def close(self) -> None:
        """Stop the heartbeat thread and release every claim still held; idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self.release_all()

    def __enter__(self) -> Claims:
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
