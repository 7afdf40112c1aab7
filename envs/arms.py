"""Deprecated: moved to :mod:`envs.robot.arms`; this module re-exports its public names.

Import from :mod:`envs.robot.arms` in new code; this path stays for existing imports.
"""

from envs.robot.arms import *  # noqa: F403
from envs.robot.arms import __all__  # noqa: F401
