"""Errors raised by the envs package (arms, scenes, controller, tasks, CLI).

Every error raised on purpose derives from :class:`EnvsError`; messages say what
was wrong and what is valid.
"""

from __future__ import annotations


class EnvsError(Exception):
    """Base class of every error the envs package raises on purpose."""


class ConfigError(EnvsError, ValueError):
    """A configuration value or override is malformed or out of its valid range."""


class UnknownNameError(EnvsError, KeyError):
    """A name (task, arm, keyframe, teacher profile, ...) is not one of the valid choices."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable.
        return str(self.args[0]) if self.args else ""


class InvalidCommandError(EnvsError, ValueError):
    """A command given to the controller or an environment is malformed (shape, NaN, inf)."""


class StoreError(EnvsError):
    """A sweep's result store could not be written while the sweep ran (a full disk, a
    read-only or vanished folder); the message names the file and the system's reason."""
