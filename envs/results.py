"""Deprecated: moved to :mod:`envs.outputs.results`; this module re-exports its public names.

Import from :mod:`envs.outputs.results` in new code; this path stays for existing imports.
"""

from envs.outputs.results import *  # noqa: F403
from envs.outputs.results import __all__  # noqa: F401
