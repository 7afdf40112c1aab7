"""Real tmpfs mounts for the sweep tests of a full or read-only store (root only)."""

from __future__ import annotations

import contextlib
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest


@contextlib.contextmanager
def tmpfs(folder: Path, options: str) -> Iterator[Path]:
    """A real tmpfs mounted on ``folder`` (skips the test when mounting is not allowed)."""
    folder.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
        capture_output=True,
        text=True,
    )
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {res.stderr.strip()}")
    try:
        yield folder
    finally:
        if subprocess.run(["umount", str(folder)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(folder)], capture_output=True)


def remount(folder: Path, options: str) -> None:
    """Remount (retrying while a file is open for writing: EBUSY for ``ro``)."""
    for _ in range(200):  # ro: EBUSY while a file is open for writing (a heartbeat)
        res = subprocess.run(
            ["mount", "-o", f"remount,{options}", str(folder)], capture_output=True, text=True
        )
        if res.returncode == 0:
            return
        time.sleep(0.05)
    raise AssertionError(f"cannot remount {folder} {options}: {res.stderr}")
