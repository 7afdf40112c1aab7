"""Result files: atomic JSON writes (and :func:`envs.versions.versions`, re-exported)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from envs.versions import versions
from lmds._io import atomic_write_bytes

__all__ = ["check_writable_dir", "check_writable_file", "versions", "write_json_atomic"]


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as JSON to ``path`` through a temporary file and a rename.

    A reader never sees a half-written file, and a failure leaves no file behind.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=2, sort_keys=False, allow_nan=False)
    return atomic_write_bytes(path, (text + "\n").encode())


def check_writable_dir(path: str | os.PathLike[str], what: str = "output folder") -> Path:
    """Create ``path`` (with parents) if needed and check a file can be written in it.

    Raises:
        ConfigError: the folder cannot be created or written to (says which and why).
    """
    import tempfile

    from envs.exceptions import ConfigError

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{what} {str(p)!r} exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".write-check-"):
            pass
    except OSError as exc:
        raise ConfigError(f"{what} {str(p)!r} is not writable: {exc.strerror or exc}") from exc
    return p


def check_writable_file(path: str | os.PathLike[str], what: str = "output file") -> Path:
    """Check that ``path`` can be written (its folder is created if needed).

    Raises:
        ConfigError: ``path`` is a folder, or its folder cannot be created or written to.
    """
    p = Path(path)
    from envs.exceptions import ConfigError

    if p.is_dir():
        raise ConfigError(f"{what} {str(p)!r} is a folder")
    check_writable_dir(p.parent if str(p.parent) else ".", f"the folder of {what} {str(p)!r}")
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{what} {str(p)!r} is not writable")
    return p
