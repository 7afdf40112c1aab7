"""The compiled kernels of the control step (envs.robot._*_kernels) against what they replace.

Each kernel is checked against the mink or MuJoCo function it stands in for: the SE(3)
frame-task residual and Jacobian, the posture task and the limits (``mink``), the
quaternion conversions and angular velocities (``mujoco.mju_*``), the closed-form QP
solution (``numpy.linalg.solve`` and DAQP) and the obstacle broadphase (the exact sphere
to box distance).
"""

from __future__ import annotations

from ctypes import c_int

import daqp
import mink
import mujoco
import numpy as np
import pytest

from envs.robot import _ik_kernels as IK
from envs.robot import _lie_kernels as L
from envs.robot.controller import CartesianVelocityController
from envs.robot.scene import SceneConfig, build_scene, compile_scene


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


# Rotations whose trace is negative exercise every branch of mju_mat2Quat.
_BRANCH_QUATS = [
    np.array([1.0, 0.0, 0.0, 0.0]),
    np.array([0.0, 1.0, 0.0, 0.0]),  # 180 deg about x
    np.array([0.0, 0.0, 1.0, 0.0]),  # about y
    np.array([0.0, 0.0, 0.0, 1.0]),  # about z
    np.array([0.1, 0.9, 0.3, -0.2]),
    np.array([0.1, -0.2, 0.9, 0.3]),
    np.array([0.1, 0.3, -0.2, 0.9]),
]


def test_quaternion_conversions_match_mujoco():
    rng = np.random.default_rng(0)
    quats = [q / np.linalg.norm(q) for q in _BRANCH_QUATS] + [_random_quat(rng) for _ in range(200)]
    for q in quats:
        mat_ref = np.empty(9)
        mujoco.mju_quat2Mat(mat_ref, q)
        mat = np.empty(9)
        L.quat2mat(q, mat)
        np.testing.assert_allclose(mat, mat_ref, atol=1e-15)
        quat_ref = np.empty(4)
        mujoco.mju_mat2Quat(quat_ref, mat_ref)
        quat = np.empty(4)
        L.mat2quat(mat_ref, quat)
        np.testing.assert_allclose(quat, quat_ref, atol=1e-15)


def test_rotation_velocity_matches_mujoco():
    rng = np.random.default_rng(1)
    for k in range(200):
        a = _random_quat(rng)
        # Small rotations (one control step), large ones, and none at all.
        axis = rng.normal(size=3)
        angle = [0.0, 1e-9, 1e-3, 1.0, 3.1][k % 5]
        d = np.empty(4)
        mujoco.mju_axisAngle2Quat(d, axis / np.linalg.norm(axis), angle)
        b = np.empty(4)
        mujoco.mju_mulQuat(b, d, a)
        inv = np.empty(4)
        mujoco.mju_negQuat(inv, a)
        diff = np.empty(4)
        mujoco.mju_mulQuat(diff, b, inv)
        ref = np.empty(3)
        mujoco.mju_quat2Vel(ref, diff, 1.0)
        ref /= 0.002
        out = np.empty(3)
        L.rotation_velocity(b, a, 0.002, out)
        np.testing.assert_allclose(out, ref, atol=1e-9)


@pytest.fixture(scope="module")
def wam_ik():
    scene = build_scene(SceneConfig(arm="wam"))
    model = compile_scene(scene.root)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(scene.names.keyframe).id)
    ctrl = CartesianVelocityController.from_scene(model, data, scene.names)
    ctrl.reset()
    return model, ctrl


@pytest.mark.parametrize("scale", [0.0, 1e-7, 1e-3, 0.3, 1.5])
def test_frame_qp_is_mink_objective_and_bounds(wam_ik, scale):
    """H, c and the box of the compiled QP equal the sum of mink's task objectives and its
    limits' bounds, from tiny frame errors (a control step) to large ones."""
    model, ctrl = wam_ik
    ik = ctrl.ik
    conf = ik.conf
    rng = np.random.default_rng(int(scale * 1e7) + 3)
    n = 7
    vi = np.arange(n)
    for _ in range(25):
        q = ctrl.home_q + rng.normal(0.0, 0.4, n)
        q = np.clip(q, ik.q_lower, ik.q_upper)
        conf.update(q)
        frame = conf.get_transform_frame_to_world(ik.frame_task.frame_name, "site")
        target = frame @ mink.SE3.exp(rng.normal(0.0, scale, 6)) if scale else frame
        ik.frame_task.set_target(target)
        posture = ctrl.home_q + rng.normal(0.0, 0.1, n)
        ik.posture_task.set_target(posture)
        damping = 1e-12
        # mink's own QP: the two task objectives, its damping and the LM term.
        H_ref = np.zeros((n, n))
        c_ref = np.zeros(n)
        for task in (ik.frame_task, ik.posture_task):
            obj = task.compute_qp_objective(conf)
            H_ref += obj.H
            c_ref += obj.c
        H_ref += damping * np.eye(n)
        lower = np.maximum(ik.config_limit.gain * (ik.q_lower - q), -ik._vmax_dt)
        upper = np.minimum(ik.config_limit.gain * (ik.q_upper - q), ik._vmax_dt)
        jac = np.zeros((6, model.nv))
        mujoco.mj_jacSite(model, conf.data, jac[:3], jac[3:], ik._site_id)
        H, c = np.empty((n, n)), np.empty(n)
        lo, hi = np.empty(n), np.empty(n)
        sid = ik._site_id
        IK.frame_qp(
            conf.data.site_xpos[sid], conf.data.site_xmat[sid], jac[:3], jac[3:],
            target.wxyz_xyz, ik._cost, ik.frame_task.gain, ik.frame_task.lm_damping, q,
            posture, ik.posture_task.cost[0] ** 2 * ik.posture_task.gain,
            np.full(n, ik.posture_task.cost[0] ** 2 + damping),
            np.stack([ik.q_lower, ik.q_upper]), ik.config_limit.gain, ik._vmax_dt, vi,
            H, c, lo, hi,
        )  # fmt: skip
        # mink's SE(3) Jacobian coefficients cancel at small angles ((1 - cos t) / t^2 at
        # t = 1e-3 keeps ten digits), so two implementations of its formulas agree to
        # about 1e-12 relative there; a wrong term would differ by O(t).
        scale_h = np.abs(H_ref).max()
        np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-10 * scale_h)
        np.testing.assert_allclose(c, c_ref, rtol=0, atol=1e-10 * max(np.abs(c_ref).max(), 1e-3))
        np.testing.assert_allclose(lo, lower, rtol=0, atol=1e-15)
        np.testing.assert_allclose(hi, upper, rtol=0, atol=1e-15)


def _random_qp(rng, n=7):
    A = rng.normal(size=(n, n))
    H = A @ A.T + 0.1 * np.eye(n)
    c = rng.normal(size=n)
    return H, c


def test_closed_form_solution_and_box_test():
    rng = np.random.default_rng(5)
    n = 7
    L = np.empty((n, n))
    for k in range(100):
        H, c = _random_qp(rng, n)
        x_ref = np.linalg.solve(H, -c)
        width = [10.0, 0.5 * np.abs(x_ref).max()][k % 2]
        lo, hi = np.full(n, -width), np.full(n, width)
        x = np.empty(n)
        state = IK.solve_unconstrained(H, c, lo, hi, x, L)
        np.testing.assert_allclose(x, x_ref, rtol=1e-10, atol=1e-12)
        inside = bool(np.all((x_ref >= lo) & (x_ref <= hi)))
        assert state == (0 if inside else 1)
        if inside:  # then it is the box QP's solution, as DAQP finds it
            sol, _, flag, _ = daqp.solve(H, c, np.zeros((0, n)), hi, lo, np.zeros(n, dtype=c_int))
            assert flag > 0
            np.testing.assert_allclose(x, sol, rtol=1e-9, atol=1e-12)


def test_closed_form_rejects_an_indefinite_hessian():
    n = 7
    H = np.eye(n)
    H[3, 3] = -1.0
    x = np.empty(n)
    state = IK.solve_unconstrained(
        H, np.ones(n), np.full(n, -1.0), np.full(n, 1.0), x, np.empty((n, n))
    )
    assert state == -1


def test_near_bounds_boundaries():
    lo, hi = np.zeros(3), np.ones(3)
    assert not IK.near_bounds(np.full(3, 0.5), lo, hi)
    assert IK.near_bounds(np.array([0.5, 1e-9, 0.5]), lo, hi)
    assert IK.near_bounds(np.array([0.5, 0.5, 1.0 - 1e-9]), lo, hi)
    assert not IK.near_bounds(np.array([0.5, 2e-9, 1.0 - 2e-9]), lo, hi)


def test_broadphase_is_a_lower_bound_of_the_true_distance(wam_ik):
    """Every pair the kernel culls is truly farther than the detection distance, and the
    slack it reports never exceeds the true margin."""
    model, ctrl = wam_ik
    limit = ctrl.ik.collision_limit
    assert limit is not None
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    found = np.empty(limit._grid.size, dtype=np.int64)
    culled = 0
    for _ in range(60):
        data.qpos[:7] = np.clip(
            ctrl.home_q + rng.normal(0.0, 0.8, 7), ctrl.joint_lower, ctrl.joint_upper
        )
        mujoco.mj_kinematics(model, data)
        count, slack = IK.sphere_box_broadphase(
            data.geom_xpos, data.geom_xmat, limit._arm_u, limit._obs_u, limit._aabb_c,
            limit._aabb_h, limit._reach, limit._reach_dist, limit._grid, found,
        )  # fmt: skip
        kept = set(found[:count].tolist())
        for idx, (g1, g2) in enumerate(limit.geom_id_pairs):
            if idx in kept or idx not in set(limit._grid[limit._grid >= 0].tolist()):
                continue
            culled += 1
            dist = mujoco.mj_geomDistance(model, data, g1, g2, 10.0, None)
            assert dist > limit.collision_detection_distance
            if count == 0:
                assert dist - limit.collision_detection_distance >= slack - 1e-12
    assert culled > 0


def test_clearance_query_equals_every_pair_queried(wam_ik):
    """The broadphase-filtered clearance is exactly the minimum over every pair."""
    from envs.robot.obstacle_limit import ClearanceQuery

    model, ctrl = wam_ik
    limit = ctrl.ik.collision_limit
    arm = sorted(set(limit._arm_u.tolist()))
    obstacles = sorted(set(limit._obs_u.tolist()))
    query = ClearanceQuery(model, arm, obstacles, cap=0.05)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(11)
    below_cap = 0
    for _ in range(80):
        data.qpos[:7] = np.clip(
            ctrl.home_q + rng.normal(0.0, 0.8, 7), ctrl.joint_lower, ctrl.joint_upper
        )
        mujoco.mj_kinematics(model, data)
        brute = 0.05
        for a in arm:
            for o in obstacles:
                brute = min(brute, mujoco.mj_geomDistance(model, data, a, o, 0.05, None))
        assert query(data) == brute
        below_cap += brute < 0.05
    assert below_cap > 0  # some configurations come within the cap
    assert ClearanceQuery(model, arm, [], cap=0.05)(data) == np.inf


def test_pattern_distance_kernel_is_the_numpy_formula_bit_for_bit():
    """The polishing tracker's compiled nearest-pattern-point distance equals the numpy
    expression it replaced (difference, row-wise sum of squares, minimum) exactly."""
    from envs.tasks.polish_v1 import _min_sqdist_2d
    from envs.tasks.registry import make_task

    points = np.asarray(make_task("polish-v2", "kuka", None, 3).pattern_2d)
    rng = np.random.default_rng(2)
    for u, w in rng.normal(0.0, 0.1, (2000, 2)):
        work = points - (u, w)
        assert _min_sqdist_2d(points, u, w) == float(np.min(np.einsum("ij,ij->i", work, work)))
    assert _min_sqdist_2d(points[:0], 0.0, 0.0) == np.inf
