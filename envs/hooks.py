"""Deprecated: moved to :mod:`envs.teaching.hooks`; this module re-exports its public names.

Import from :mod:`envs.teaching.hooks` in new code; this path stays for existing imports.
"""

from envs.teaching.hooks import *  # noqa: F403
from envs.teaching.hooks import __all__  # noqa: F401
