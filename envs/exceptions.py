"""Errors raised by the envs package (arms, scenes, controller, tasks, outputs, sweeps, CLI).

Every error raised on purpose derives from :class:`EnvsError`; messages say what
was wrong and what is valid. Where a builtin error has long been the documented one,
the class derives from it too (:class:`ConfigError` is a ``ValueError``, ...), so
``except ValueError`` keeps working.

:class:`UnknownNameError` derives from :class:`lmds.exceptions.UnknownNameError` as well,
so ``except lmds.exceptions.UnknownNameError`` catches an unknown name from either
package (a task, an arm or a teacher profile as well as a LASA shape or a learner).
Importing lmds loads numpy and scipy, so that class is defined on first use
(``envs/_unknown_name.py``): this module, and :mod:`envs.provenance` with it, which
``scripts/check_lock.py`` runs with only ``packaging`` installed, import without them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # for readers and type checkers; at run time, see __getattr__ below
    from envs._unknown_name import UnknownNameError

__all__ = [
    "ConfigError",
    "EnvsError",
    "InvalidCommandError",
    "NotFoundError",
    "StateError",
    "StoreError",
    "UnknownNameError",
]


class EnvsError(Exception):
    """Base class of every error the envs package raises on purpose."""


class ConfigError(EnvsError, ValueError):
    """A configuration value, option or override is malformed or out of its valid range,
    or a registration conflicts with an earlier one (a task name registered twice)."""


class InvalidCommandError(EnvsError, ValueError):
    """A command given to the controller or an environment is malformed (shape, NaN, inf)."""


class StateError(EnvsError, RuntimeError):
    """A call out of order: a step before ``reset``, a recording used before it was opened
    or after it was closed, a run hook started twice."""


class NotFoundError(EnvsError, FileNotFoundError):
    """A file or folder given as input does not exist (the message names it)."""


class StoreError(EnvsError):
    """A sweep's result store could not be written while the sweep ran (a full disk, a
    read-only or vanished folder); the message names the file and the system's reason."""


def __getattr__(name: str) -> Any:
    if name == "UnknownNameError":  # defined on first use: see the module docstring
        from envs._unknown_name import UnknownNameError

        return UnknownNameError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
