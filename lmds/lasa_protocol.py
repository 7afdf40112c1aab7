"""The ``lasa-rollouts-v4`` start points: 48 per LASA motion, generated from the rules.

See :func:`protocol_starts` for the rules and ``docs/lasa.md`` for the protocol.
Each group of starts draws from its own generator, seeded by :func:`protocol_seed` from
the protocol version that introduced the group. Positions are in normalised units
(:mod:`lmds.lasa_data`). Import the public names from :mod:`lmds.lasa`.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lmds.lasa_data import N_DEMOS, _check_name, _readonly, load

PROTOCOL = "lasa-rollouts-v4"
"""Name and version of the evaluation protocol this module implements."""

# Protocol constants (docs/lasa.md). Each group of starts draws from its own
# generator, seeded from the protocol version that introduced the group.
_ANCHOR_VERSION = "lasa-rollouts-v2"
_ID_OFFSET_VERSION = "lasa-rollouts-v3"
_OOD_OFFSET_VERSION = "lasa-rollouts-v4"
_N_ANCHORS = 12
_ANCHOR_SAMPLE_RANGE = (100, 850)
_RING_RADIUS_FRACTION = 0.0625
_RING_ANGLES_PER_DEMO = 4
_ID_OFFSET_FRACTIONS = (0.01, 0.02)
_N_OOD_TRAJECTORY = 8
_OOD_OFFSET_FRACTIONS = (0.05, 0.0625)

GROUP_ID_TRAJECTORY = "id_trajectory"
"""Group of the 12 in-distribution starts near the demos (rows 0-11)."""
GROUP_OOD_RING = "ood_ring"
"""Group of the 28 out-of-distribution starts around the demos' first points (rows 12-39)."""
GROUP_OOD_TRAJECTORY = "ood_trajectory"
"""Group of the 8 out-of-distribution starts farther from the demos (rows 40-47)."""


def protocol_seed(name: str, version: str = PROTOCOL) -> int:
    """The protocol's seed for a motion: the first 4 bytes of sha256(version + name), big-endian.

    Args:
        name: motion name, one of :data:`NAMES`.
        version: protocol version string, e.g. ``"lasa-rollouts-v2"``.

    Returns:
        The seed, an integer in [0, 2**32).

    Raises:
        UnknownNameError: ``name`` is not a LASA motion.
    """
    _check_name(name)
    return int.from_bytes(hashlib.sha256((version + name).encode()).digest()[:4], "big")


@dataclass(frozen=True, eq=False)
class ProtocolStarts:
    """The 48 start points of one motion under ``lasa-rollouts-v4``, in plan order.

    Rows 0-11 are ``id_trajectory``, 12-39 ``ood_ring``, 40-47 ``ood_trajectory``. All
    arrays are read-only; positions are in normalised units.

    Attributes:
        name: motion name.
        version: protocol version (:data:`PROTOCOL`).
        seed: the protocol seed of the motion for ``version`` (:func:`protocol_seed`).
        motion_extent: the motion extent L, dimensionless.
        positions: start points, shape (48, 2).
        ids: start ids such as ``"id_trajectory-00"``, shape (48,), str.
        groups: ``"id_trajectory"``, ``"ood_ring"`` or ``"ood_trajectory"``, shape (48,).
        reference_demo: demonstration each start is compared with, shape (48,), int.
        is_id: True for in-distribution (``id_trajectory``) starts, shape (48,), bool.
        sample_index: sample index of the start's anchor within its reference demo,
            -1 for ring starts, shape (48,), int.
        anchor_positions: the anchor (demo point) a trajectory start is offset from,
            NaN for ring starts, shape (48, 2).
        offset_fraction: offset length as a fraction of L, shape (48,); for ring starts
            the ring radius fraction 0.0625.
        source_anchor: index (0-11) of the anchor a trajectory start is offset from,
            -1 for ring starts, shape (48,), int.
        ring_centers: the ring centres, each demo's first point, shape (7, 2).
        ring_radius: the ring radius 0.0625 L, dimensionless.
    """

    name: str
    version: str
    seed: int
    motion_extent: float
    positions: np.ndarray
    ids: np.ndarray
    groups: np.ndarray
    reference_demo: np.ndarray
    is_id: np.ndarray
    sample_index: np.ndarray
    anchor_positions: np.ndarray
    offset_fraction: np.ndarray
    source_anchor: np.ndarray
    ring_centers: np.ndarray
    ring_radius: float

    @property
    def is_ood(self) -> np.ndarray:
        """True for out-of-distribution starts (ring and far trajectory), shape (48,)."""
        return ~self.is_id

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    @property
    def digest(self) -> str:
        """The :func:`starts_digest` of this start set."""
        return starts_digest(
            self.positions, self.ids, self.groups, self.reference_demo, self.sample_index
        )


def starts_digest(
    positions: np.ndarray,
    ids: Sequence[str],
    groups: Sequence[str],
    reference_demo: Sequence[int],
    sample_index: Sequence[int],
    *,
    decimals: int = 10,
) -> str:
    """A SHA-256 hex digest identifying a start set, robust to last-bit rounding noise.

    Hashes one line per start, ``"<id> <group> <reference_demo> <sample_index>"``, then
    the float64 little-endian bytes of ``round(positions, decimals)`` (with -0.0 mapped
    to 0.0).

    Args:
        positions: start points, shape (N, 2).
        ids: start ids, length N.
        groups: start groups, length N.
        reference_demo: reference demo per start, length N.
        sample_index: anchor sample index per start (-1 where there is none), length N.
        decimals: decimals kept before hashing the positions.

    Returns:
        The hex digest.
    """
    h = hashlib.sha256()
    labels = "\n".join(
        f"{i} {g} {int(r)} {int(s)}"
        for i, g, r, s in zip(ids, groups, reference_demo, sample_index, strict=True)
    )
    h.update(labels.encode())
    rounded = np.round(np.asarray(positions, dtype=np.float64), decimals) + 0.0
    h.update(np.ascontiguousarray(rounded, dtype="<f8").tobytes())
    return h.hexdigest()


def _farthest_point_order(points: np.ndarray, count: int) -> list[int]:
    """Greedy farthest-point selection starting from index 0.

    Each step picks the point with the largest distance to the nearest already chosen
    point; chosen points get distance -1 and ties go to the first index.
    """
    chosen = [0]
    nearest = np.linalg.norm(points - points[0], axis=1)
    nearest[chosen] = -1.0
    while len(chosen) < count:
        j = int(np.argmax(nearest))
        chosen.append(j)
        nearest = np.minimum(nearest, np.linalg.norm(points - points[j], axis=1))
        nearest[chosen] = -1.0
    return chosen


def _offset(anchor: np.ndarray, extent: float, angle: float, fraction: float) -> np.ndarray:
    return anchor + extent * fraction * np.array([np.cos(angle), np.sin(angle)])


@functools.cache
def _protocol_starts_cached(name: str) -> ProtocolStarts:
    motion = load(name)
    x = motion.positions
    extent = motion.extent

    # Anchors along the demos (from v2): 12 x (demo, sample).
    rng = np.random.default_rng(protocol_seed(name, _ANCHOR_VERSION))
    anchor_demo: list[int] = []
    anchor_sample: list[int] = []
    for _ in range(_N_ANCHORS):
        anchor_demo.append(int(rng.integers(N_DEMOS)))
        anchor_sample.append(int(rng.integers(*_ANCHOR_SAMPLE_RANGE)))
    anchors = np.array([x[d, s] for d, s in zip(anchor_demo, anchor_sample, strict=True)])

    pos: list[np.ndarray] = []
    ids: list[str] = []
    groups: list[str] = []
    ref: list[int] = []
    sidx: list[int] = []
    apos: list[np.ndarray] = []
    frac: list[float] = []
    src: list[int] = []

    def trajectory_starts(version: str, order: Sequence[int], fractions: tuple, group: str):
        """Offsets from the anchors in ``order``, one (angle, fraction) draw each."""
        rng = np.random.default_rng(protocol_seed(name, version))
        for n, k in enumerate(order):
            a = float(rng.uniform(0.0, 2.0 * np.pi))
            f = float(rng.uniform(*fractions))
            pos.append(_offset(anchors[k], extent, a, f))
            ids.append(f"{group}-{n:02d}")
            groups.append(group)
            ref.append(anchor_demo[k])
            sidx.append(anchor_sample[k])
            apos.append(anchors[k])
            frac.append(f)
            src.append(k)

    # id_trajectory (from v3): a small offset from every anchor, in anchor order.
    trajectory_starts(
        _ID_OFFSET_VERSION, range(_N_ANCHORS), _ID_OFFSET_FRACTIONS, GROUP_ID_TRAJECTORY
    )

    # ood_ring (from v2, no randomness): 4 points on a circle around each demo's start.
    radius = _RING_RADIUS_FRACTION * extent
    centers = x[:, 0, :].copy()
    for i in range(N_DEMOS):
        phase = 2.0 * np.pi * i / N_DEMOS
        for q in range(_RING_ANGLES_PER_DEMO):
            angle = phase + q * np.pi / 2.0
            pos.append(centers[i] + radius * np.array([np.cos(angle), np.sin(angle)]))
            ids.append(f"{GROUP_OOD_RING}-{len(ids) - _N_ANCHORS:02d}")
            groups.append(GROUP_OOD_RING)
            ref.append(i)
            sidx.append(-1)
            apos.append(np.full(2, np.nan))
            frac.append(_RING_RADIUS_FRACTION)
            src.append(-1)

    # ood_trajectory (from v4): larger offsets from 8 spread-out anchors.
    trajectory_starts(
        _OOD_OFFSET_VERSION,
        _farthest_point_order(anchors, _N_OOD_TRAJECTORY),
        _OOD_OFFSET_FRACTIONS,
        GROUP_OOD_TRAJECTORY,
    )

    groups_arr = np.array(groups)
    return ProtocolStarts(
        name=name,
        version=PROTOCOL,
        seed=protocol_seed(name, PROTOCOL),
        motion_extent=extent,
        positions=_readonly(np.array(pos, dtype=np.float64)),
        ids=_readonly(np.array(ids)),
        groups=_readonly(groups_arr),
        reference_demo=_readonly(np.array(ref, dtype=np.int64)),
        is_id=_readonly(groups_arr == GROUP_ID_TRAJECTORY),
        sample_index=_readonly(np.array(sidx, dtype=np.int64)),
        anchor_positions=_readonly(np.array(apos, dtype=np.float64)),
        offset_fraction=_readonly(np.array(frac, dtype=np.float64)),
        source_anchor=_readonly(np.array(src, dtype=np.int64)),
        ring_centers=_readonly(centers),
        ring_radius=float(radius),
    )


def protocol_starts(name: str) -> ProtocolStarts:
    """The 48 ``lasa-rollouts-v4`` start points of a motion, generated from the rules.

    With ``x_d`` the normalised positions of demo ``d`` and ``L`` the motion extent:

    * anchors: a generator seeded with ``protocol_seed(name, "lasa-rollouts-v2")`` draws
      12 times ``d = integers(7)`` then ``s = integers(100, 850)``; anchor ``x_d[s]``;
    * ``id_trajectory`` (rows 0-11): a generator seeded from ``"lasa-rollouts-v3"`` draws
      for each anchor in order ``a = uniform(0, 2 pi)``, ``f = uniform(0.01, 0.02)``;
      start = anchor + ``L f (cos a, sin a)``, reference demo ``d``;
    * ``ood_ring`` (rows 12-39): for demo ``i``, 4 points ``x_i[0] + 0.0625 L (cos t,
      sin t)`` at ``t = 2 pi i / 7 + {0, 1, 2, 3} pi / 2``, reference demo ``i``;
    * ``ood_trajectory`` (rows 40-47): 8 anchors by greedy farthest-point selection from
      anchor 0; a generator seeded from ``"lasa-rollouts-v4"`` draws for each, in
      selection order, ``a = uniform(0, 2 pi)``, ``f = uniform(0.05, 0.0625)``.

    Args:
        name: motion name, one of :data:`NAMES`.

    Returns:
        The start set (cached; arrays read-only).

    Raises:
        UnknownNameError: ``name`` is not a LASA motion.
    """
    return _protocol_starts_cached(_check_name(name))
