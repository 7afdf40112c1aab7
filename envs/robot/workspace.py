"""The documented tracking workspace of an arm: an axis-aligned box of end-effector positions.

Each arm's box is a fact of the arm, kept in its record (``envs.robot.arms.ArmSpec.workspace``);
:data:`WORKSPACES` (arm name -> box) is derived from that registry. It is a read-only view of
that registry, looked up when read (``envs.robot.arms`` imports :class:`WorkspaceBox` from
here, so this module cannot import it first).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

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


class _RegistryWorkspaces(Mapping[str, WorkspaceBox]):
    """Arm name -> ``ArmSpec.workspace``, read from the arm registry on each access.

    A view rather than a copy because ``envs.robot.arms`` imports :class:`WorkspaceBox`
    from this module: the registry is looked up when the view is read, never at import.
    """

    @staticmethod
    def _specs() -> Mapping[str, Any]:
        from envs.robot.arms import ARM_SPECS

        return ARM_SPECS

    def __getitem__(self, arm: str) -> WorkspaceBox:
        from envs.robot.arms import arm_spec

        return arm_spec(arm).workspace  # UnknownNameError (a KeyError) lists the arms

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs())

    def __len__(self) -> int:
        return len(self._specs())

    def __repr__(self) -> str:
        return f"WORKSPACES({dict(self)!r})"


WORKSPACES: Mapping[str, WorkspaceBox] = _RegistryWorkspaces()
"""Arm name -> its documented tracking box (``envs.robot.arms.ArmSpec.workspace``, base at the
world origin), in the registry's order; read-only."""
