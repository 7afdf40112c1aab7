"""Deprecated: moved to :mod:`envs.teaching.teacher`; this module re-exports its public names.

Import from :mod:`envs.teaching.teacher` in new code; this path stays for existing imports.
"""

from envs.teaching.teacher import *  # noqa: F403
from envs.teaching.teacher import __all__  # noqa: F401
