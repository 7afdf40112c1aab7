"""The documented tracking workspace of each arm: an axis-aligned box of end-effector positions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["WORKSPACES", "WorkspaceBox"]


@dataclass(frozen=True)
class WorkspaceBox:
    """An axis-aligned box of end-effector positions in the world frame.

    Attributes:
        center: Box centre, shape (3,), [m].
        half_size: Half extents along x, y, z, shape (3,), [m].
    """

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]

    @property
    def lower(self) -> np.ndarray:
        """Lower corner, shape (3,), [m]."""
        return np.asarray(self.center) - np.asarray(self.half_size)

    @property
    def upper(self) -> np.ndarray:
        """Upper corner, shape (3,), [m]."""
        return np.asarray(self.center) + np.asarray(self.half_size)

    def contains(self, points: npt.ArrayLike) -> np.ndarray:
        """Which points lie inside: points shape (N, 3) or (3,), [m] -> bool (N,) or ()."""
        p = np.asarray(points, dtype=float)
        return np.all((p >= self.lower) & (p <= self.upper), axis=-1)


WORKSPACES: dict[str, WorkspaceBox] = {
    # Arm base at the world origin on the table top (z = 0), flange held pointing down
    # as at ``home``. Measured (benchmarks/workspace.py, docs/controller.md): inside
    # these boxes the controller tracks straight lines and circles without saturating.
    "kuka": WorkspaceBox(center=(0.58, 0.0, 0.30), half_size=(0.12, 0.20, 0.13)),
    "wam": WorkspaceBox(center=(0.56, 0.0, 0.32), half_size=(0.15, 0.20, 0.15)),
}
"""The documented tracking workspace of each arm (base at the world origin)."""
