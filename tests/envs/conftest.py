"""Shared set-up of the envs tests."""

from __future__ import annotations

import os

# dm_control picks an OpenGL backend when imported; the tests never render, and without a
# display the default (GLFW) warns. scripts/test.sh disables rendering as well.
os.environ.setdefault("MUJOCO_GL", "disable")
