"""Deprecated: moved to :mod:`envs.robot.controller`; this module re-exports its public names.

Import from :mod:`envs.robot.controller` in new code; this path stays for existing imports.
"""

from envs.robot.controller import *  # noqa: F403
from envs.robot.controller import __all__  # noqa: F401
