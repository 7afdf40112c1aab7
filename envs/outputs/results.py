"""Result files: atomic JSON writes (and :func:`envs.versions.versions`, re-exported)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from envs.versions import versions
from lmds._io import atomic_write_bytes

__all__ = ["versions", "write_json_atomic"]


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as JSON to ``path`` through a temporary file and a rename.

    A reader never sees a half-written file, and a failure leaves no file behind.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=2, sort_keys=False, allow_nan=False)
    return atomic_write_bytes(path, (text + "\n").encode())
