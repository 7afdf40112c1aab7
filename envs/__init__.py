"""MuJoCo benchmark suite for LMDS on 7-DoF arms (arms, scenes, controller, tasks).

``envs.ALL`` (the task names) and ``envs.load(name, arm=..., seed=..., config=...)`` are
resolved lazily (and ``envs.__version__``, the distribution's version, which is
``lmds.__version__``), so that ``import envs`` stays light (no MuJoCo import).
"""

from __future__ import annotations

from typing import Any

__all__ = ["ALL", "__version__", "load"]


def __getattr__(name: str) -> Any:
    if name == "ALL":
        from envs.tasks.registry import all_names

        return all_names()
    if name == "__version__":
        from lmds import __version__

        return __version__
    if name == "load":
        from envs.tasks.registry import load

        return load
    raise AttributeError(f"module 'envs' has no attribute {name!r}")
