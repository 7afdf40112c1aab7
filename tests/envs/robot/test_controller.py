"""Tests of the Cartesian-velocity controller (envs.robot.controller) on the real arms."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import pytest

import envs.robot.ik as ik_module
from envs.exceptions import ConfigError, InvalidCommandError, StateError, UnknownNameError
from envs.robot.arms import ARMS, arm_spec, pinocchio_model
from envs.robot.controller import (
    MODES,
    WORKSPACES,
    CartesianVelocityController,
    ControllerConfig,
    ControlStatus,
)
from envs.robot.scene import SceneConfig, build_scene, compile_scene

DT = 0.002


def make(arm: str, mode: str = "torque", **config):
    """A composed scene (arm on the table), reset to home, and its controller."""
    scene = build_scene(SceneConfig(arm=arm))
    model = compile_scene(scene.root)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(scene.names.keyframe).id)
    ctrl = CartesianVelocityController.from_scene(
        model, data, scene.names, config=ControllerConfig(mode=mode, **config)
    )
    ctrl.reset()
    return model, data, ctrl, scene.names


def run(ctrl, velocities, angular=None) -> list[ControlStatus]:
    out = []
    for k, v in enumerate(velocities):
        out.append(ctrl.step(v, None if angular is None else angular[k]))
    return out


def rel_errors(statuses, skip: int = 25) -> np.ndarray:
    return np.array(
        [s.velocity_error / np.linalg.norm(s.commanded_velocity) for s in statuses[skip:]]
    )


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("mode", MODES)
def test_tracks_a_straight_line_and_holds_the_orientation(arm, mode):
    _, _, ctrl, _ = make(arm, mode)
    v = np.array([0.06, -0.08, 0.05])  # 0.11 m/s, diagonal
    q0 = ctrl.ee_quaternion
    p0 = ctrl.ee_position
    statuses = run(ctrl, [v] * 300)  # 0.6 s, from rest: a step in velocity
    errors = rel_errors(statuses, skip=75)  # after the 0.15 s start transient
    assert np.median(errors) < 0.02
    assert np.percentile(errors, 95) < 0.05
    assert not any(s.saturated for s in statuses)
    # The end effector went where the integrated command says.
    assert np.linalg.norm(ctrl.ee_position - (p0 + v * 300 * DT)) < 3e-3
    # Orientation held (default: no angular velocity).
    assert max(s.orientation_error for s in statuses) < 5e-3
    dot = abs(float(ctrl.ee_quaternion @ q0))
    assert 2 * np.arccos(min(dot, 1.0)) < 5e-3


@pytest.mark.parametrize("mode", MODES)
def test_tracks_a_circle(mode):
    _, _, ctrl, _ = make("kuka", mode)
    speed, radius = 0.15, 0.08
    omega = speed / radius
    t = np.arange(600) * DT
    vel = np.stack([np.zeros_like(t), -np.sin(omega * t), np.cos(omega * t)], axis=1) * speed
    statuses = run(ctrl, vel)
    assert np.median(rel_errors(statuses)) < 0.02
    assert max(s.orientation_error for s in statuses) < 5e-3


def test_follows_an_angular_velocity_command():
    _, _, ctrl, _ = make("wam", "torque")
    w = np.array([0.0, 0.0, 0.4])
    statuses = run(ctrl, [np.zeros(3)] * 250, angular=[w] * 250)
    achieved = np.array([s.achieved_angular_velocity for s in statuses[25:]])
    assert np.median(np.linalg.norm(achieved - w, axis=1)) < 0.02 * np.linalg.norm(w)
    assert np.median([np.linalg.norm(s.achieved_velocity) for s in statuses[25:]]) < 2e-3


@pytest.mark.parametrize(
    "bad",
    [
        [0.1, 0.0],
        [[0.1, 0.0, 0.0]],
        [0.1, np.nan, 0.0],
        [np.inf, 0.0, 0.0],
        ["a", "b", "c"],
        None,
    ],
)
def test_malformed_commands_raise(bad):
    _, _, ctrl, _ = make("kuka")
    with pytest.raises(InvalidCommandError):
        ctrl.step(bad)
    with pytest.raises(InvalidCommandError):
        ctrl.step(np.zeros(3), bad if bad is not None else [1.0])
    # The controller is still usable afterwards.
    status = ctrl.step(np.zeros(3))
    assert np.all(np.isfinite(status.achieved_velocity))


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("mode", MODES)
def test_unreachable_target_saturates_without_nan(arm, mode):
    model, data, ctrl, names = make(arm, mode)
    lead = ctrl.config.max_lead
    statuses = run(ctrl, [np.array([0.6, 0.0, 0.2])] * 1500)  # 3 s, far out of reach
    assert all(np.all(np.isfinite(s.achieved_velocity)) for s in statuses)
    assert all(np.isfinite(s.position_error) for s in statuses)
    assert np.all(np.isfinite(data.qpos))
    assert statuses[-1].saturated
    assert sum(s.saturated for s in statuses[-500:]) == 500
    # The reference never runs away from the arm.
    assert max(s.position_error for s in statuses) < lead + 0.01
    # The commanded velocity is reported, and the achieved one falls short of it.
    assert np.allclose(statuses[-1].commanded_velocity, [0.6, 0.0, 0.2])
    assert np.linalg.norm(statuses[-1].achieved_velocity) < 0.3
    _assert_within_limits(model, data, names)


def _assert_within_limits(model, data, names, tol=0.02):
    for j in names.joints:
        jid = model.joint(j).id
        lo, hi = model.jnt_range[jid]
        q = data.qpos[model.jnt_qposadr[jid]]
        assert lo - tol <= q <= hi + tol, j


@pytest.mark.parametrize("mode", MODES)
def test_joint_limits_respected(mode):
    # Towards the base at constant height: the KUKA's elbow (joint4) runs into its limit.
    model, data, ctrl, names = make("kuka", mode)
    statuses = run(ctrl, [np.array([-0.2, 0.0, 0.0])] * 1000)
    assert any(s.limit_active for s in statuses)
    assert statuses[-1].saturated
    q_ref = ctrl.q_ref
    assert np.all(q_ref >= ctrl.joint_lower - 1e-9)
    assert np.all(q_ref <= ctrl.joint_upper + 1e-9)
    _assert_within_limits(model, data, names)
    # Commanding back out recovers tracking.
    back = run(ctrl, [np.array([0.1, 0.0, 0.0])] * 300)
    assert not back[-1].saturated
    assert np.median(rel_errors(back, skip=100)) < 0.02


def test_keeps_off_the_table():
    model, data, ctrl, names = make("wam", "torque")
    statuses = run(ctrl, [np.array([0.0, 0.0, -0.25])] * 1000)  # 0.5 m down: table at z = 0
    assert statuses[-1].saturated
    arm_geoms = {model.geom(g).id for g in names.arm_collision_geoms}
    table = {model.geom(g).id for g in names.table_geoms}
    for c in data.contact[: data.ncon]:
        pair = {int(c.geom1), int(c.geom2)}
        assert not (pair & arm_geoms and pair & table)
    assert ctrl.ee_position[2] > 0.0


def test_same_commands_give_the_same_trajectory():
    rng = np.random.default_rng(7)
    commands = rng.uniform(-0.1, 0.1, size=(300, 3))
    trajectories = []
    for _ in range(2):
        _, data, ctrl, _ = make("wam", "position")
        qs = []
        for v in commands:
            ctrl.step(v)
            qs.append(data.qpos.copy())
        trajectories.append(np.array(qs))
    assert np.array_equal(trajectories[0], trajectories[1])


def test_box_backend_solves_the_same_problem_as_mink_solve_ik():
    rng = np.random.default_rng(3)
    commands = rng.uniform(-0.15, 0.15, size=(200, 3))
    commands[:, 2] -= 0.12  # head for the table, so collision rows become active
    refs = {}
    for backend in ("box", "mink"):
        _, _, ctrl, _ = make("kuka", "torque", ik_backend=backend)
        q = []
        for v in commands:
            ctrl.step(v)
            q.append(ctrl.q_ref)
        refs[backend] = np.array(q)
    np.testing.assert_allclose(refs["box"], refs["mink"], atol=1e-7)


def test_obstacle_broadphase_keeps_every_constraint():
    model, data, ctrl, _ = make("kuka")
    limit = ctrl.ik.collision_limit
    spec = arm_spec("kuka")
    rng = np.random.default_rng(0)
    conf = mink.Configuration(model)
    found = 0
    for _ in range(200):
        q = data.qpos.copy()
        q[:7] = rng.uniform(spec.joint_limits[:, 0], spec.joint_limits[:, 1])
        conf.update(q)
        limit.broadphase = True
        fast = limit.compute_qp_inequalities(conf, DT)
        limit.broadphase = False
        full = limit.compute_qp_inequalities(conf, DT)
        np.testing.assert_array_equal(fast.h, full.h)
        np.testing.assert_array_equal(fast.G, full.G)
        found += int(np.isfinite(full.h).sum())
    limit.broadphase = True
    assert found > 0  # some configurations do come close to the table


@pytest.mark.parametrize("failure", ["qp", "hessian"])
def test_solver_failure_holds_the_reference_and_is_reported(monkeypatch, failure):
    _, _, ctrl, _ = make("kuka", "position")
    ctrl.step(np.array([0.05, 0.0, 0.0]))
    q_before = ctrl.q_ref

    def failing_solve(*args, **kwargs):
        return np.full(7, np.nan), np.nan, -1, {}

    real_step = ik_module._kernels.ik_step

    def box_active(*args):  # the closed form leaves the box: the QP must be solved
        real_step(*args)
        return 1

    if failure == "qp":  # DAQP fails on the box QP
        monkeypatch.setattr(ik_module._kernels, "ik_step", box_active)
        monkeypatch.setattr(ik_module.daqp, "solve", failing_solve)
    else:  # a Hessian that is not positive definite: no closed form, and DAQP fails too
        ctrl.ik._arm_par[1] = -1e6
        monkeypatch.setattr(ik_module.daqp, "solve", failing_solve)
    status = ctrl.step(np.array([0.05, 0.0, 0.0]))
    assert status.solver_failed
    assert status.saturated
    np.testing.assert_array_equal(ctrl.q_ref, q_before)
    assert np.all(ctrl.qd_ref == 0.0)
    assert np.all(np.isfinite(status.achieved_velocity))


def test_config_validation():
    with pytest.raises(ConfigError, match="available: position, torque"):
        ControllerConfig(mode="velocity")
    with pytest.raises(ConfigError):
        ControllerConfig(control_dt=0.0)
    with pytest.raises(ConfigError):
        ControllerConfig(posture_cost=-1.0)
    with pytest.raises(ConfigError):
        ControllerConfig(limit_gain=1.5)
    with pytest.raises(ConfigError, match="unknown ControllerConfig field"):
        ControllerConfig().replace(gain=3.0)
    assert ControllerConfig().replace(mode="torque").mode == "torque"


def test_construction_errors():
    spec = arm_spec("kuka")
    model = mujoco.MjModel.from_xml_path(str(spec.scene_path))
    data = mujoco.MjData(model)
    kwargs = dict(
        joint_names=spec.joint_names, actuator_names=spec.actuator_names, site_name=spec.site_name
    )
    with pytest.raises(UnknownNameError, match=r"available: .*attachment_site"):
        CartesianVelocityController(model, data, **{**kwargs, "site_name": "tool"})
    with pytest.raises(UnknownNameError):
        CartesianVelocityController(model, data, **kwargs, obstacle_geoms=["no_such_geom"])
    with pytest.raises(ConfigError, match="pinocchio"):
        CartesianVelocityController(model, data, **kwargs, config=ControllerConfig(mode="torque"))
    with pytest.raises(ConfigError, match="multiple"):
        CartesianVelocityController(
            model, data, **kwargs, config=ControllerConfig(control_dt=0.003)
        )
    ctrl = CartesianVelocityController(model, data, **kwargs)
    with pytest.raises(StateError, match="reset"):
        ctrl.step(np.zeros(3))


def test_unprefixed_arm_scene_and_finer_physics():
    # The arm's own scene file (no prefix), physics at 1 ms under a 2 ms control step.
    spec = arm_spec("kuka")
    model = mujoco.MjModel.from_xml_path(str(spec.scene_path))
    model.opt.timestep = 0.001
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    ctrl = CartesianVelocityController(
        model,
        data,
        joint_names=spec.joint_names,
        actuator_names=spec.actuator_names,
        site_name=spec.site_name,
        obstacle_geoms=["table_top"],
        pinocchio_model=pinocchio_model("kuka"),
        velocity_limits=spec.velocity_limits,
        config=ControllerConfig(mode="torque"),
    )
    ctrl.reset()
    np.testing.assert_allclose(ctrl.home_q, spec.home_q)
    statuses = run(ctrl, [np.array([0.0, 0.1, 0.0])] * 200)
    assert np.median(rel_errors(statuses)) < 0.02
    assert abs(statuses[-1].time - 200 * DT) < 1e-9


def test_workspace_boxes_contain_home():
    for arm in ARMS:
        _, _, ctrl, _ = make(arm)
        assert WORKSPACES[arm].contains(ctrl.ee_position)
