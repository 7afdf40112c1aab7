"""Deprecated: moved to :mod:`envs.outputs.report`; this module re-exports its public names.

Import from :mod:`envs.outputs.report` in new code; this path stays for existing imports.
"""

from envs.outputs.report import *  # noqa: F403
from envs.outputs.report import __all__  # noqa: F401
