"""Shared set-up of the teacher tests: a short-budget teacher config and a straight intent."""

from __future__ import annotations

import numpy as np
import pytest

from envs.tasks.base import Intent
from envs.tasks.config import override
from envs.tasks.paths import ReferencePath
from envs.tasks.registry import make_task


@pytest.fixture
def config():
    """``reach-obstacle-v1``'s config with a 1 cm tolerance and short corrections."""
    return override(
        make_task("reach-obstacle-v1").config,
        {
            "teacher.tolerance": 0.01,
            "teacher.contact_margin": 0.02,
            "teacher.correction_time": 0.5,
            "teacher.budget": 0.8,
            "teacher.speed": 0.1,
            "record_every": 10,
        },
    )


@pytest.fixture
def intent():
    """A 20 cm straight intent along +x at z = 0.3 m (201 points)."""
    pts = np.stack([np.linspace(0.5, 0.7, 201), np.zeros(201), np.full(201, 0.3)], axis=1)
    return Intent(ReferencePath(pts))
