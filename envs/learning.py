"""Deprecated: moved to :mod:`envs.teaching.loop`; this module re-exports its public names.

Import from :mod:`envs.teaching.loop` in new code; this path stays for existing imports.
"""

from envs.teaching.loop import *  # noqa: F403
from envs.teaching.loop import __all__  # noqa: F401
