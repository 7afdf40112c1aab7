"""Errors raised by the lmds library.

Every error the library raises on purpose derives from :class:`LMDSError`, so callers
can catch the library's errors in one place; where a builtin error is the natural one,
the class derives from it too (:class:`InvalidInputError` is a ``ValueError``, ...).
:class:`UnknownNameError` is also the base of ``envs.exceptions.UnknownNameError``:
``except UnknownNameError`` catches an unknown name from either package.
"""

from __future__ import annotations


class LMDSError(Exception):
    """Base class of every error the lmds library raises on purpose."""


class InvalidInputError(LMDSError, ValueError):
    """An argument has the wrong shape, is not finite, or is out of its valid range."""


class UnknownNameError(LMDSError, KeyError):
    """A name (LASA shape, learner, ...) is not one of the valid choices.

    The one base of the unknown-name errors: ``envs.exceptions.UnknownNameError``
    (tasks, arms, teacher profiles, ...) derives from it.
    """

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable.
        return str(self.args[0]) if self.args else ""


class ModelFormatError(LMDSError, ValueError):
    """A saved model file is malformed or of an unsupported format version."""


class UnknownLearnerError(UnknownNameError):
    """A learner name or a learner setting is not one of the valid choices."""


class LearnerLoadError(LMDSError):
    """A learner cannot be loaded or built: a third-party distribution's entry point
    fails, or a learner's package is not installed."""


class WorkerError(LMDSError, RuntimeError):
    """A call run in a worker process raised; the message names the original error's
    type and message, then its traceback."""


class LPVDSFitError(LMDSError, RuntimeError):
    """The LPV-DS semidefinite programme could not be solved (the message gives the
    solver and its status)."""
