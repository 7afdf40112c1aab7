"""Scene composition: names, parts, placement, validation, and stepping without warnings."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from envs.exceptions import ConfigError, UnknownNameError
from envs.robot.arms import ARMS, arm_spec
from envs.robot.scene import (
    BoxSpec,
    SceneConfig,
    SurfaceSpec,
    TableSpec,
    TargetSpec,
    build_scene,
    compile_scene,
    scene_names,
)

WALL = BoxSpec("wall", pos=(0.45, 0.25, 0.15), size=(0.05, 0.1, 0.15), quat=(1, 0, 0, 1))
GOAL = TargetSpec("goal", pos=(0.5, -0.2, 0.25), radius=0.03)
PAD = SurfaceSpec(pos=(0.55, 0.0, 0.05), size=(0.12, 0.1, 0.004))


def full_config(arm: str, **kwargs) -> SceneConfig:
    return SceneConfig(arm=arm, obstacles=(WALL,), targets=(GOAL,), surface=PAD, **kwargs)


@pytest.fixture(scope="module", params=ARMS)
def composed(request):
    scene = build_scene(full_config(request.param))
    model = compile_scene(scene.root)
    return scene, model


def home_data(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


def test_default_scene_is_the_kuka_on_the_table() -> None:
    scene = build_scene()
    model = compile_scene(scene.root)
    assert scene.names.arm == "kuka" and scene.config == SceneConfig()
    assert model.nq == model.nu == 7 and model.nkey == 1
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_prefixed_names_exist(composed) -> None:
    scene, model = composed
    names = scene.names
    assert names.prefix == "arm/"
    assert names.joints == tuple(f"arm/joint{i}" for i in range(1, 8))
    assert names.actuators == tuple(f"arm/actuator{i}" for i in range(1, 8))
    assert names.site == "arm/attachment_site" and names.base_body == "arm/link0"
    assert [model.joint(i).name for i in range(model.njnt)] == list(names.joints)
    assert [model.actuator(i).name for i in range(model.nu)] == list(names.actuators)
    for body in names.arm_bodies:
        model.body(body)
    arm_geoms = {model.geom(g).bodyid[0] for g in names.arm_collision_geoms}
    assert arm_geoms == {model.body(b).id for b in names.arm_bodies}
    collide = [model.geom(g).contype[0] for g in names.arm_collision_geoms]
    assert all(c > 0 for c in collide)
    assert names.obstacle_geoms == ("wall",) and names.target_sites == ("goal",)
    assert names.surface_geom == "surface"
    for geom in (*names.obstacle_geoms, *names.table_geoms, names.surface_geom, names.floor_geom):
        assert model.geom(geom).bodyid == 0  # static
    assert scene_names(scene.config) == names


def test_custom_prefix() -> None:
    scene = build_scene(SceneConfig(arm="wam", prefix="robot"))
    model = compile_scene(scene.root)
    assert scene.names.site == "robot/attachment_site"
    assert model.joint("robot/joint4").id == 3
    assert model.actuator("robot/actuator7").id == 6


def test_parts_are_where_the_config_says(composed) -> None:
    _, model = composed
    data = home_data(model)
    wall = model.geom("wall")
    np.testing.assert_allclose(data.geom("wall").xpos, WALL.pos)
    np.testing.assert_allclose(wall.size, WALL.size)
    np.testing.assert_allclose(wall.quat, np.array([1, 0, 0, 1]) / np.sqrt(2))
    assert wall.type == mujoco.mjtGeom.mjGEOM_BOX
    np.testing.assert_allclose(data.site("goal").xpos, GOAL.pos)
    assert model.site("goal").size[0] == pytest.approx(0.03)
    np.testing.assert_allclose(data.geom("surface").xpos, PAD.pos)
    np.testing.assert_allclose(model.geom("surface").size, PAD.size)
    table = TableSpec()
    top = model.geom("table_top")
    assert top.pos[2] + top.size[2] == pytest.approx(table.top_z)
    assert model.geom("floor").pos[2] == pytest.approx(table.top_z - table.height)
    for i in range(1, 5):  # legs stand on the floor and hold the top
        leg = model.geom(f"table_leg{i}")
        assert leg.pos[2] - leg.size[2] == pytest.approx(table.top_z - table.height)
        assert leg.pos[2] + leg.size[2] == pytest.approx(table.top_z - table.thickness)


def test_composed_scene_matches_the_arm_scene_file(composed) -> None:
    """Same world frame as assets/<arm>/scene.xml: same home flange pose, table top height."""
    scene, model = composed
    file_model = mujoco.MjModel.from_xml_path(str(arm_spec(scene.names.arm).scene_path))
    a, b = home_data(model), home_data(file_model)
    np.testing.assert_allclose(a.site(scene.names.site).xpos, b.site("attachment_site").xpos)
    np.testing.assert_allclose(a.qpos, b.qpos)
    np.testing.assert_allclose(model.geom("table_top").pos, file_model.geom("table_top").pos)
    np.testing.assert_allclose(model.geom("table_top").size, file_model.geom("table_top").size)
    np.testing.assert_allclose(model.actuator_gainprm, file_model.actuator_gainprm)
    np.testing.assert_allclose(model.dof_armature, file_model.dof_armature)


def test_home_has_no_contact(composed) -> None:
    _, model = composed
    data = home_data(model)
    assert data.ncon == 0, [
        (model.geom(c.geom1).name, model.geom(c.geom2).name) for c in data.contact
    ]


@pytest.mark.parametrize("arm", ARMS)
def test_moving_the_base_moves_the_arm(arm) -> None:
    quat = np.array([np.cos(0.3), 0, 0, np.sin(0.3)])  # yaw 0.6 rad
    shift = np.array([0.1, -0.05, 0.08])
    moved = compile_scene(build_scene(SceneConfig(arm=arm, base_pos=shift, base_quat=quat)).root)
    still = compile_scene(build_scene(SceneConfig(arm=arm)).root)
    a, b = home_data(moved), home_data(still)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    expected = shift + rot.reshape(3, 3) @ b.site("arm/attachment_site").xpos
    np.testing.assert_allclose(a.site("arm/attachment_site").xpos, expected, atol=1e-12)
    np.testing.assert_allclose(a.body("arm/link0").xpos, shift, atol=1e-12)
    names = scene_names(SceneConfig(arm=arm, base_pos=shift, base_quat=quat))
    np.testing.assert_allclose(names.base_pose.pos, shift)
    np.testing.assert_allclose(names.base_pose.quat, quat)


def test_scene_without_table() -> None:
    scene = build_scene(SceneConfig(arm="wam", table=None))
    model = compile_scene(scene.root)
    assert scene.names.table_geoms == () and scene.names.floor_geom is None
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table_top") == -1


def test_mjcf_root_can_be_edited_before_compiling() -> None:
    scene = build_scene(SceneConfig(arm="kuka"))
    scene.root.worldbody.add("site", name="extra", pos=(0.3, 0.0, 0.3))
    model = compile_scene(scene.root)
    assert model.site("extra").id >= 0


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("seed", [0, 7])
def test_composed_scene_steps_one_second_without_warnings(arm, seed) -> None:
    model = compile_scene(build_scene(full_config(arm)).root)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    rng = np.random.default_rng(seed)
    low, high = model.actuator_ctrlrange.T
    for step in range(round(1.0 / model.opt.timestep)):
        if step % 10 == 0:
            data.ctrl[:] = np.clip(model.key("home").ctrl + rng.normal(0, 0.5, 7), low, high)
        mujoco.mj_step(model, data)
    counts = {mujoco.mjtWarning(i).name: data.warning[i].number for i in range(len(data.warning))}
    assert not any(counts.values()), counts
    assert np.all(np.isfinite(data.qpos))


def test_same_seed_same_trajectory() -> None:
    model = compile_scene(build_scene(full_config("kuka")).root)

    def run(seed: int) -> np.ndarray:
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        rng = np.random.default_rng(seed)
        for _ in range(100):
            data.ctrl[:] = model.key_ctrl[0] + rng.normal(0, 0.3, 7)
            mujoco.mj_step(model, data)
        return data.qpos.copy()

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_configs_are_frozen_and_normalised() -> None:
    config = full_config("wam")
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.arm = "kuka"  # type: ignore[misc]
    box = BoxSpec("b", pos=[0, 0, 0], size=np.array([0.1, 0.1, 0.1]), quat=(2, 0, 0, 0))
    assert box.pos == (0.0, 0.0, 0.0) and box.quat == (1.0, 0.0, 0.0, 0.0)
    assert isinstance(box.size, tuple)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: BoxSpec("b", pos=(0, np.nan, 0), size=(1, 1, 1)), "must be finite"),
        (lambda: BoxSpec("b", pos=(0, 0, 0), size=(1, 0, 1)), "must be positive"),
        (lambda: BoxSpec("b", pos=(0, 0), size=(1, 1, 1)), "must be 3 numbers"),
        (lambda: BoxSpec("b", pos=(0, 0, 0), size=(1, 1, 1), quat=(0, 0, 0, 0)), "non-zero"),
        (lambda: BoxSpec("a/b", pos=(0, 0, 0), size=(1, 1, 1)), "no '/'"),
        (lambda: BoxSpec("b", pos=(0, 0, 0), size=(1, 1, 1), rgba=(1, 1, 1, 2)), r"in \[0, 1\]"),
        (lambda: TargetSpec("t", pos=(0, 0, 0), radius=-0.01), "positive finite"),
        (lambda: TargetSpec("t", pos=(0, 0, np.inf)), "must be finite"),
        (lambda: SurfaceSpec(size=(0.1, 0.1, -0.001)), "must be positive"),
        (lambda: TableSpec(height=0.01), "must exceed its thickness"),
        (lambda: TableSpec(half_size=(0.5, 0)), "must be positive"),
        (lambda: SceneConfig(base_pos=(0, 0, np.nan)), "base_pos must be finite"),
        (lambda: SceneConfig(timestep=0), "timestep must be a positive"),
        (lambda: SceneConfig(prefix="arm/"), "no '/'"),
        (lambda: SceneConfig(obstacles=(WALL, WALL)), "duplicate"),
        (lambda: SceneConfig(targets=(GOAL, GOAL)), "duplicate"),
        (lambda: SceneConfig(obstacles=(BoxSpec("floor", (0, 0, 0), (1, 1, 1)),)), "reserved"),
        (lambda: SceneConfig(obstacles=((0, 0, 0),)), "BoxSpec"),
    ],
)
def test_invalid_configs_raise_config_error(make, message) -> None:
    with pytest.raises(ConfigError, match=message):
        make()


def test_unknown_arm() -> None:
    with pytest.raises(UnknownNameError, match="available: wam, kuka"):
        SceneConfig(arm="ur5")
