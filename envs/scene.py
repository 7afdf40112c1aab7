"""Deprecated: moved to :mod:`envs.robot.scene`; this module re-exports its public names.

Import from :mod:`envs.robot.scene` in new code; this path stays for existing imports.
"""

from envs.robot.scene import *  # noqa: F403
from envs.robot.scene import __all__  # noqa: F401
