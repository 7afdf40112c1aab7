"""Errors raised by the lmds library.

Every error the library raises on bad input derives from :class:`LMDSError`, so
callers can catch the library's errors in one place.
"""

from __future__ import annotations


class LMDSError(Exception):
    """Base class of every error the lmds library raises on purpose."""


class InvalidInputError(LMDSError, ValueError):
    """An argument has the wrong shape, is not finite, or is out of its valid range."""


class UnknownNameError(LMDSError, KeyError):
    """A name (LASA shape, method, ...) is not one of the valid choices."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable.
        return str(self.args[0]) if self.args else ""


class ModelFormatError(LMDSError, ValueError):
    """A saved model file is malformed or of an unsupported format version."""


class UnknownLearnerError(UnknownNameError):
    """A learner name or a learner setting is not one of the valid choices."""


class LearnerLoadError(LMDSError):
    """A learner registered by a third-party distribution cannot be loaded or built."""
