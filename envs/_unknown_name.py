"""The envs package's :class:`UnknownNameError`, imported as ``envs.exceptions.UnknownNameError``.

It derives from both :class:`envs.exceptions.EnvsError` and
:class:`lmds.exceptions.UnknownNameError` (a ``KeyError`` with a readable message);
it lives here because importing lmds loads numpy and scipy, which
:mod:`envs.exceptions` does only when this class is first asked for.
"""

from __future__ import annotations

from envs.exceptions import EnvsError
from lmds.exceptions import UnknownNameError as _LmdsUnknownNameError

__all__ = ["UnknownNameError"]


class UnknownNameError(EnvsError, _LmdsUnknownNameError):
    """A name (task, arm, keyframe, teacher profile, ...) is not one of the valid choices.

    Also an :class:`lmds.exceptions.UnknownNameError` (hence an ``LMDSError`` and a
    ``KeyError``): ``except lmds.exceptions.UnknownNameError`` catches the unknown names
    of both packages.
    """

    __module__ = "envs.exceptions"  # where it is imported from (and pickled by)
