"""Deprecated: moved to :mod:`envs.outputs.rerun`; this module re-exports its public names.

Import from :mod:`envs.outputs.rerun` in new code; this path stays for existing imports.
"""

from envs.outputs.rerun import *  # noqa: F403
from envs.outputs.rerun import __all__  # noqa: F401
