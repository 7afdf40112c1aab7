"""A third-party learner distribution written into a folder, for the entry-point tests.

``write_distribution(root, ...)`` writes a package and its ``.dist-info`` (METADATA and
``entry_points.txt`` in the group ``lmds_bench.learners``) under ``root``; with ``root``
on the path (``PYTHONPATH`` or ``sys.path``) ``importlib.metadata`` finds it as an
installed distribution.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

DAMPED = '''
import numpy as np


class Damped:
    def __init__(self, original, factor):
        self._f, self.factor, self.n_points = original, factor, 0
        self.dim, self.attractor = original.dim, original.attractor

    def velocity(self, x):
        return self.factor * self._f.velocity(x)

    def velocity_batch(self, X):
        return self.factor * self._f.velocity_batch(X)

    def add_demonstration(self, X, Xdot):
        self.n_points += len(X)
        return len(X)


def make_damped(original, *, factor: float = 0.5):
    """The original DS slowed down by a constant factor.

    More text.
    """
    return Damped(original, factor)
'''
"""A learner module: ``make_damped(original, factor=0.5)``, the original DS times a factor."""


def write_distribution(
    root: Path, dist: str, version: str, entries: list[str], extra: str = ""
) -> None:
    """Write package ``dist`` (the :data:`DAMPED` module plus ``extra`` source) and its
    dist-info, version ``version``, declaring ``entries`` (``"name = module:attr"``)."""
    pkg = root / dist
    pkg.mkdir()
    (pkg / "__init__.py").write_text(DAMPED + textwrap.dedent(extra))
    info = root / f"{dist}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text("[lmds_bench.learners]\n" + "\n".join(entries) + "\n")
