"""The arm models: names, published kinematics and limits (docs/arms.md), home pose, stepping."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from envs.exceptions import ConfigError, UnknownNameError
from envs.robot.arms import ARMS, ASSETS_DIR, ArmSpec, arm_spec

DEG = np.pi / 180

# Published numbers (Barrett D1001, iiwa 14 R820), transcribed independently of envs/arms.py.
WAM_LIMITS = [
    (-2.6, 2.6),
    (-2.0, 2.0),
    (-2.8, 2.8),
    (-0.9, 3.1),
    (-4.76, 1.24),
    (-1.6, 1.6),
    (-3.0, 3.0),
]
KUKA_LIMITS_DEG = [170, 120, 170, 120, 170, 120, 175]
KUKA_VEL_DEG = [85, 85, 100, 75, 130, 135, 135]
# Standard DH (Spong): a, alpha, d per joint, from the Barrett WAM table.
WAM_DH = [
    (0, -np.pi / 2, 0),
    (0, np.pi / 2, 0),
    (0.045, -np.pi / 2, 0.55),
    (-0.045, np.pi / 2, 0),
    (0, -np.pi / 2, 0.3),
    (0, np.pi / 2, 0),
    (0, 0, 0.06),
]
WAM_SHOULDER_HEIGHT = 0.35  # chosen in assets/wam (not published)
KUKA_SEGMENTS = [0.1575, 0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081, 0.045]


def load(path) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_path(str(path))
    return model, mujoco.MjData(model)


@pytest.fixture(scope="module", params=ARMS)
def arm(request) -> tuple[ArmSpec, mujoco.MjModel, mujoco.MjData]:
    spec = arm_spec(request.param)
    model, data = load(spec.xml_path)
    return spec, model, data


@pytest.fixture(scope="module", params=ARMS)
def scene(request) -> tuple[ArmSpec, mujoco.MjModel, mujoco.MjData]:
    spec = arm_spec(request.param)
    model, data = load(spec.scene_path)
    return spec, model, data


def test_arm_names_and_unknown_arm() -> None:
    assert ARMS == ("wam", "kuka")
    with pytest.raises(UnknownNameError, match=r"unknown arm 'ur5'; available: wam, kuka"):
        arm_spec("ur5")


def test_spec_paths_are_in_assets(arm) -> None:
    spec, _, _ = arm
    assert spec.xml_path == ASSETS_DIR / spec.name / f"{spec.name}.xml"
    assert spec.xml_path.is_file() and spec.scene_path.is_file()
    assert (ASSETS_DIR / spec.name / "README.md").is_file()


def test_spec_arrays_are_read_only_and_validated(arm) -> None:
    spec, _, _ = arm
    with pytest.raises(ValueError):
        spec.home_q[0] = 1.0
    with pytest.raises(ConfigError, match="home_q must have shape"):
        ArmSpec(**{**spec.__dict__, "home_q": np.zeros(6)})


def test_joint_and_actuator_names(arm) -> None:
    spec, model, _ = arm
    assert model.nq == model.nv == model.nu == 7
    assert [model.joint(i).name for i in range(model.njnt)] == list(spec.joint_names)
    assert spec.joint_names == tuple(f"joint{i}" for i in range(1, 8))
    assert [model.actuator(i).name for i in range(model.nu)] == [
        f"actuator{i}" for i in range(1, 8)
    ]
    for i in range(model.nu):  # actuator i drives joint i
        assert model.actuator_trnid[i, 0] == model.joint(spec.joint_names[i]).id
    assert model.site(spec.site_name).bodyid == model.body("link7").id
    assert model.body(spec.base_body).parentid == 0
    assert [model.key(i).name for i in range(model.nkey)] == ["home"]


def test_joint_limits_match_arms_md(arm) -> None:
    spec, model, _ = arm
    if spec.name == "wam":
        published = np.array(WAM_LIMITS)
        np.testing.assert_allclose(spec.velocity_limits, 2.0)  # chosen, see README
    else:
        published = np.array([(-d, d) for d in KUKA_LIMITS_DEG]) * DEG
        np.testing.assert_allclose(spec.velocity_limits, np.array(KUKA_VEL_DEG) * DEG)
    np.testing.assert_allclose(spec.joint_limits, published, atol=1e-5)
    np.testing.assert_allclose(model.jnt_range, spec.joint_limits, atol=0)
    assert np.all(model.jnt_limited == 1)
    # Position actuators: command range = joint range, positive stiffness and damping.
    np.testing.assert_allclose(model.actuator_ctrlrange, model.jnt_range)
    kp = model.actuator_gainprm[:, 0]
    assert np.all(kp > 0)
    np.testing.assert_allclose(model.actuator_biasprm[:, 1], -kp)
    assert np.all(model.actuator_biasprm[:, 2] < 0)  # -kv
    assert np.all(model.dof_armature > 0) and np.all(model.dof_damping > 0)


def test_options(arm) -> None:
    _, model, _ = arm
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def _joint_positions(model, data, q) -> np.ndarray:
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    return data.xanchor.copy(), data.xaxis.copy()


def test_wam_matches_dh_table() -> None:
    model, data = load(arm_spec("wam").xml_path)
    rng = np.random.default_rng(3)
    site = model.site("attachment_site").id

    def dh(q):
        t = np.eye(4)
        t[2, 3] = WAM_SHOULDER_HEIGHT
        for (a, alpha, d), theta in zip(WAM_DH, q, strict=True):
            ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
            t = t @ np.array(
                [
                    [ct, -st * ca, st * sa, a * ct],
                    [st, ct * ca, -ct * sa, a * st],
                    [0, sa, ca, d],
                    [0, 0, 0, 1],
                ]
            )
        return t

    for _ in range(20):
        q = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        t = dh(q)
        np.testing.assert_allclose(data.site_xpos[site], t[:3, 3], atol=1e-12)
        np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), t[:3, :3], atol=1e-12)


def test_wam_straight_up_shoulder_to_flange_is_091() -> None:
    model, data = load(arm_spec("wam").xml_path)
    anchors, _ = _joint_positions(model, data, np.zeros(7))
    flange = data.site("attachment_site").xpos
    shoulder = anchors[1]  # J1 and J2 meet at the shoulder
    np.testing.assert_allclose(anchors[0], shoulder, atol=1e-12)
    np.testing.assert_allclose(flange - shoulder, [0, 0, 0.91], atol=1e-12)
    np.testing.assert_allclose(anchors[3] - shoulder, [0.045, 0, 0.55], atol=1e-12)  # elbow


def test_kuka_distances_and_axes_match_arms_md() -> None:
    model, data = load(arm_spec("kuka").xml_path)
    anchors, axes = _joint_positions(model, data, np.zeros(7))
    points = np.vstack([data.body("link0").xpos, anchors, data.site("attachment_site").xpos])
    np.testing.assert_allclose(np.diff(points[:, 2]), KUKA_SEGMENTS, atol=1e-12)
    np.testing.assert_allclose(points[:, :2], 0, atol=1e-12)  # straight up
    height = points[:, 2]
    # base to shoulder (J2), shoulder to elbow (J4), elbow to wrist (J6), wrist to flange
    np.testing.assert_allclose(
        [height[2], height[4] - height[2], height[6] - height[4], height[8] - height[6]],
        [0.36, 0.42, 0.40, 0.126],
        atol=1e-12,
    )
    z, y = [0, 0, 1], [0, 1, 0]
    np.testing.assert_allclose(axes, [z, y, z, y, z, y, z], atol=1e-12)


def test_home_keyframe_is_well_conditioned(arm) -> None:
    spec, model, data = arm
    key = model.key("home")
    np.testing.assert_allclose(key.qpos, spec.home_q)
    np.testing.assert_allclose(key.ctrl, spec.home_q)
    margin = np.minimum(
        spec.home_q - spec.joint_limits[:, 0], spec.joint_limits[:, 1] - spec.home_q
    )
    assert margin.min() > 0.5
    mujoco.mj_resetDataKeyframe(model, data, key.id)
    mujoco.mj_forward(model, data)
    jac = np.zeros((6, 7))
    site = model.site(spec.site_name).id
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site)
    singular = np.linalg.svd(jac, compute_uv=False)
    assert singular[-1] > 0.15, singular
    # Each wrist and elbow hinge is bent well away from its straight (q = 0) configuration.
    assert abs(spec.home_q[3]) > 1.0 and abs(spec.home_q[5]) > 0.35
    # End effector 0.4-0.6 m in front of the base, 0.2-0.4 m above the table, pointing down.
    x = data.site_xpos[site]
    assert 0.4 <= x[0] <= 0.6 and abs(x[1]) < 1e-9 and 0.2 <= x[2] <= 0.4, x
    tool_z = data.site_xmat[site].reshape(3, 3)[:, 2]
    assert tool_z[2] < -0.95


def test_home_touches_nothing(scene) -> None:
    spec, model, data = scene
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0, [
        (model.geom(c.geom1).name, model.geom(c.geom2).name) for c in data.contact
    ]
    # The flange sits above the table top (z = 0) and over it.
    top = model.geom("table_top")
    x = data.site(spec.site_name).xpos
    assert np.all(np.abs(x[:2] - top.pos[:2]) < top.size[:2])
    assert x[2] > top.pos[2] + top.size[2] + 0.2


def test_collision_classes(arm) -> None:
    _, model, _ = arm
    visual = (model.geom_contype == 0) & (model.geom_conaffinity == 0)
    assert np.all(model.geom_group[visual] == 2)
    assert np.all(model.geom_group[~visual] == 3)
    primitives = [mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER]
    primitives += [mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_SPHERE]
    assert np.all(np.isin(model.geom_type[~visual], primitives))
    for i in range(1, 8):  # every moving link has collision geometry
        assert np.any(model.geom_bodyid[~visual] == model.body(f"link{i}").id)
    assert model.nexclude >= 7


def step_noisy(model: mujoco.MjModel, seconds: float, seed: int) -> mujoco.MjData:
    """Step from home for ``seconds`` under seeded noisy position commands; return the data."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    rng = np.random.default_rng(seed)
    low, high = model.actuator_ctrlrange.T
    home = model.key("home").ctrl
    for step in range(round(seconds / model.opt.timestep)):
        if step % 10 == 0:
            data.ctrl[:] = np.clip(home + rng.normal(0.0, 0.5, model.nu), low, high)
        mujoco.mj_step(model, data)
    return data


def assert_no_warnings(data: mujoco.MjData) -> None:
    counts = {mujoco.mjtWarning(i).name: data.warning[i].number for i in range(len(data.warning))}
    assert not any(counts.values()), counts
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


@pytest.mark.parametrize("seed", [0, 1])
def test_scene_steps_one_second_without_warnings(scene, seed) -> None:
    _, model, _ = scene
    data = step_noisy(model, 1.0, seed)
    assert_no_warnings(data)
    assert data.time == pytest.approx(1.0)
    assert np.all(data.qpos >= model.jnt_range[:, 0] - 0.05)
    assert np.all(data.qpos <= model.jnt_range[:, 1] + 0.05)


def test_arm_holds_home(scene) -> None:
    """The position servos hold the home pose against gravity to within a few centiradians."""
    _, model, _ = scene
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert_no_warnings(data)
    assert np.abs(data.qpos - model.key("home").qpos).max() < 0.05
    assert np.abs(data.qvel).max() < 1e-2
