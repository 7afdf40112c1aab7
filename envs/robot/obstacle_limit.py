"""Obstacle avoidance as an IK limit: mink's collision avoidance with a tighter broadphase."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import mink
import mujoco
import numpy as np
from mink.limits.collision_avoidance_limit import (
    compute_contact_normal_jacobian as _contact_normal_jacobian,
)

from envs.exceptions import ConfigError
from envs.robot import _ik_kernels as _kernels
from envs.robot.controller_config import ControllerConfig

__all__ = ["ClearanceQuery", "ObstacleAvoidanceLimit", "obstacle_limit"]


class ObstacleAvoidanceLimit(mink.CollisionAvoidanceLimit):
    """mink's collision avoidance between arm geoms and obstacle geoms, with a tighter
    broadphase.

    mink's own broadphase compares bounding spheres, which for a table top (a 1.2 m box)
    keeps every pair. Here each pair is culled when the arm geom's bounding sphere is
    farther than the detection distance from the obstacle's bounding box (in the
    obstacle's frame): a valid lower bound of the true distance, so the constraint is
    the same as mink's unfiltered one. The constraint rows, bounds and normal Jacobians
    are mink's (:meth:`mink.CollisionAvoidanceLimit.compute_qp_inequalities`).

    When nothing survives, the smallest margin is kept and later calls on the same data
    return no survivor without the broadphase while no arm geom or obstacle has moved by
    half that margin since (and no obstacle has rotated): a conservative bound, so the
    result is the one the full broadphase would give.
    """

    def __init__(
        self, model: mujoco.MjModel, arm: Sequence[int], obstacles: Sequence[int], **kwargs: Any
    ) -> None:
        super().__init__(model, geom_pairs=[(list(arm), list(obstacles))], **kwargs)
        # mink builds the pairs through a set; sort them so the constraint rows, and
        # hence the solution, never depend on hashing order.
        self.geom_id_pairs = sorted(self.geom_id_pairs)
        self.max_num_contacts = len(self.geom_id_pairs)
        self.broadphase = True
        self.broadphase_min_pairs = 0
        obstacle_set = set(int(g) for g in obstacles)
        pairs = np.array(self.geom_id_pairs, dtype=int).reshape(-1, 2)
        first_is_obstacle = np.array([int(a) in obstacle_set for a, _ in pairs], dtype=bool)
        self._obs = np.where(first_is_obstacle, pairs[:, 0], pairs[:, 1])
        self._arm = np.where(first_is_obstacle, pairs[:, 1], pairs[:, 0])
        unbounded = np.isin(
            model.geom_type[self._obs],
            [int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_HFIELD)],
        )
        self._always = np.nonzero(unbounded)[0]
        self._tested = np.nonzero(~unbounded)[0]
        # Grid of (obstacle, arm geom) for the bounded obstacles: one batched
        # transform per step instead of one per pair.
        tested = np.nonzero(~unbounded)[0]
        self._arm_u = np.unique(self._arm[tested])
        self._obs_u = np.unique(self._obs[tested])
        grid = np.full((self._obs_u.size, self._arm_u.size), -1, dtype=int)
        for idx in tested:
            o = np.searchsorted(self._obs_u, self._obs[idx])
            g = np.searchsorted(self._arm_u, self._arm[idx])
            grid[o, g] = idx
        self._grid = grid
        self._reach = (model.geom_rbound[self._arm_u] + self.collision_detection_distance) ** 2

        # Skipping the broadphase: the (obstacle, arm geom) margins of the last full
        # broadphase and the geom positions it saw (see _broadphase_survivors).
        self._reach_dist = model.geom_rbound[self._arm_u] + self.collision_detection_distance
        self._watched = np.concatenate([self._arm_u, self._obs_u])
        self._seen_data: mujoco.MjData | None = None
        self._seen_xpos = np.empty((self._watched.size, 3))
        self._seen_xmat = np.empty((self._obs_u.size, 9))
        self._slack = -np.inf
        self._empty = np.zeros(0, dtype=int)
        self._aabb_c = np.ascontiguousarray(model.geom_aabb[self._obs_u, :3])
        self._aabb_h = np.ascontiguousarray(model.geom_aabb[self._obs_u, 3:])
        self._found = np.empty(max(int(grid.size), 1), dtype=np.int64)

    def _broadphase_survivors(self, data: mujoco.MjData) -> np.ndarray:
        if self._arm_u.size == 0:
            return self._always
        xpos = data.geom_xpos
        xmat = data.geom_xmat
        if self._always.size == 0 and data is self._seen_data:
            # Certainly no survivor: after the last full broadphase every arm sphere
            # was at least ``slack`` beyond the detection distance of every obstacle
            # box, and since then no arm geom nor obstacle moved by more than
            # ``moved`` (obstacles not rotated). The sphere-box distance is
            # 1-Lipschitz in either position, so every pair is still farther than
            # slack - 2 * moved > 0 (1e-9 m kept for rounding).
            if _kernels.unmoved(
                xpos, xmat, self._watched, self._seen_xpos, self._obs_u, self._seen_xmat,
                self._slack,
            ):  # fmt: skip
                return self._empty
        count, slack = _kernels.sphere_box_broadphase(
            xpos,
            xmat,
            self._arm_u,
            self._obs_u,
            self._aabb_c,
            self._aabb_h,
            self._reach,
            self._reach_dist,
            self._grid,
            self._found,
        )
        found = self._found[:count]
        # Remember the margins for the next call (only worth it when none survived).
        if count == 0 and self._always.size == 0:
            self._slack = slack
            self._seen_xpos[:] = xpos[self._watched]
            self._seen_xmat[:] = xmat[self._obs_u]
            self._seen_data = data
        else:
            self._seen_data = None
        if self._always.size:
            return np.concatenate([self._always, found])
        return found.copy()

    def active_rows(
        self, configuration: mink.Configuration, dt: float, survivors: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The finite rows of :meth:`compute_qp_inequalities` (same order and values),
        given this configuration's broadphase survivors: (G, h) with m rows."""
        model = self.model
        data = configuration.data
        fromto, normal, jac1, jac2 = self._fromto, self._normal, self._jac1, self._jac2
        distmax = self.collision_detection_distance
        min_dist = self.minimum_distance_from_collisions
        gain = self.gain
        relaxation = self.bound_relaxation
        rows = []
        bounds = []
        for idx in np.sort(survivors):
            geom1_id, geom2_id = self.geom_id_pairs[idx]
            dist = mujoco.mj_geomDistance(model, data, geom1_id, geom2_id, distmax, fromto)
            if abs(dist - distmax) < 1e-12:
                continue
            row = _contact_normal_jacobian(
                model, data, geom1_id, geom2_id, fromto, normal, jac1, jac2
            )
            if dist > min_dist:
                bound = (gain * (dist - min_dist) / dt) + relaxation
            else:
                bound = relaxation
            if not math.isfinite(bound):
                continue
            sign = -1.0 if dist >= 0 else 1.0
            rows.append(sign * row)
            bounds.append(bound)
        if not rows:
            return np.zeros((0, model.nv)), np.zeros(0)
        return np.array(rows), np.array(bounds)


def obstacle_limit(
    model: mujoco.MjModel,
    config: ControllerConfig,
    joint_ids: Sequence[int],
    obstacles: Sequence[int],
    arm: Sequence[int] | None,
) -> ObstacleAvoidanceLimit | None:
    """The IK's obstacle-avoidance limit between the arm's and the obstacle geoms.

    Args:
        model: the MuJoCo model.
        config: the controller settings (gain, minimum and detection distances [m]).
        joint_ids: the arm's joint ids.
        obstacles: obstacle geom ids; empty: no limit (returns None).
        arm: the arm's geom ids; None: every colliding geom on the bodies the arm
            joints move.

    Raises:
        ConfigError: no arm geom collides.
    """
    if not obstacles:
        return None
    if arm is None:
        moved = set()
        for jid in joint_ids:
            moved.add(int(model.jnt_bodyid[jid]))
        # Every descendant of a body moved by an arm joint moves with the arm.
        for b in range(model.nbody):
            p = b
            while p > 0:
                if p in moved:
                    moved.add(b)
                    break
                p = int(model.body_parentid[p])
        arm = [
            g
            for g in range(model.ngeom)
            if int(model.geom_bodyid[g]) in moved
            and (model.geom_contype[g] or model.geom_conaffinity[g])
        ]
    if not arm:
        raise ConfigError("collision avoidance needs arm geoms; none collide in this model")
    return ObstacleAvoidanceLimit(
        model,
        arm,
        obstacles,
        gain=config.collision_gain,
        minimum_distance_from_collisions=config.collision_min_distance,
        collision_detection_distance=config.collision_detection_distance,
    )


class ClearanceQuery:
    """The distance between the arm and the obstacles, capped: ``min(cap, min_pairs d)``.

    ``d`` is MuJoCo's ``mj_geomDistance`` of an (arm geom, obstacle geom) pair; it is
    asked only for pairs whose arm-geom bounding sphere comes within ``cap`` of the
    obstacle's bounding box (:func:`envs.robot._ik_kernels.sphere_box_broadphase`, a lower
    bound of the true distance), so the result is the one of querying every pair.
    Planes and height fields are always queried.

    Args:
        model: the MuJoCo model.
        arm: the arm's geom ids.
        obstacles: the obstacle geom ids.
        cap: the largest distance reported [m].
    """

    def __init__(
        self, model: mujoco.MjModel, arm: Sequence[int], obstacles: Sequence[int], cap: float
    ) -> None:
        self.model = model
        self.cap = float(cap)
        arm_ids = np.asarray(arm, dtype=np.int64)
        obs_ids = np.asarray(obstacles, dtype=np.int64)
        unbounded = np.isin(
            model.geom_type[obs_ids],
            [int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_HFIELD)],
        )
        # Pairs in the order (arm geom, obstacle), the arguments of mj_geomDistance.
        self._always = [(int(a), int(o)) for o in obs_ids[unbounded] for a in arm_ids]
        bounded = obs_ids[~unbounded]
        self._pairs = [(int(a), int(o)) for o in bounded for a in arm_ids]
        self._obs = bounded
        self._arm = arm_ids
        self._grid = np.arange(len(self._pairs), dtype=np.int64).reshape(bounded.size, arm_ids.size)
        self._aabb_c = np.ascontiguousarray(model.geom_aabb[bounded, :3])
        self._aabb_h = np.ascontiguousarray(model.geom_aabb[bounded, 3:])
        self._reach = model.geom_rbound[arm_ids] + self.cap
        self._reach_sq = self._reach**2
        self._found = np.empty(max(len(self._pairs), 1), dtype=np.int64)
        self.empty = not self._pairs and not self._always

    def __call__(self, data: mujoco.MjData) -> float:
        """The capped clearance [m] in the state of ``data`` (kinematics up to date)."""
        if self.empty:
            return math.inf
        model, cap = self.model, self.cap
        best = cap
        if self._pairs:
            count, _ = _kernels.sphere_box_broadphase(
                data.geom_xpos, data.geom_xmat, self._arm, self._obs, self._aabb_c,
                self._aabb_h, self._reach_sq, self._reach, self._grid, self._found,
            )  # fmt: skip
            pairs = self._pairs
            for k in range(count):
                a, o = pairs[self._found[k]]
                best = min(best, mujoco.mj_geomDistance(model, data, a, o, cap, None))
        for a, o in self._always:
            best = min(best, mujoco.mj_geomDistance(model, data, a, o, cap, None))
        return best
