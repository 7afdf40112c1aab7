"""Deprecated: moved to :mod:`envs.tasks.registry`; this module re-exports its public names.

Import from :mod:`envs.tasks.registry` in new code; this path stays for existing imports.
"""

from envs.tasks.registry import *  # noqa: F403
from envs.tasks.registry import __all__  # noqa: F401
