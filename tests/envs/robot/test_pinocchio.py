"""pinocchio and MuJoCo agree on the arms: kinematics, Jacobians, gravity, mass matrix, base."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from envs.exceptions import ConfigError, UnknownNameError
from envs.robot.arms import ARMS, Pose, arm_spec, pinocchio_model, pinocchio_model_from_mjcf
from envs.robot.scene import SceneConfig, build_scene, compile_scene

N_CONFIGS = 100
TOL = 1e-9
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# A base pose with a tilt, so that a wrong placement also changes the gravity torques.
MOVED_POS = np.array([0.2, -0.15, 0.4])
MOVED_QUAT = np.array([0.9, 0.1, -0.2, 0.3]) / np.linalg.norm([0.9, 0.1, -0.2, 0.3])


class Pair:
    """A MuJoCo model and a pinocchio model of the same arm, with the site to compare."""

    def __init__(self, arm: str, mj_model, pin_model, site, qpos_adr) -> None:
        self.arm = arm
        self.mj, self.mjd = mj_model, mujoco.MjData(mj_model)
        self.pin, self.pind = pin_model, pin_model.createData()
        self.site = mj_model.site(site).id
        self.frame = pin_model.getFrameId("attachment_site")
        self.qadr = np.asarray(qpos_adr)

    def set(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        self.mjd.qpos[self.qadr] = q
        self.mjd.qvel[self.qadr] = 0.0 if v is None else v
        mujoco.mj_forward(self.mj, self.mjd)

    def configs(self, seed: int, n: int = N_CONFIGS) -> np.ndarray:
        rng = np.random.default_rng(seed)
        return rng.uniform(self.pin.lowerPositionLimit, self.pin.upperPositionLimit, (n, 7))


def arm_pair(name: str) -> Pair:
    spec = arm_spec(name)
    model = mujoco.MjModel.from_xml_path(str(spec.xml_path))
    return Pair(name, model, pinocchio_model(name), spec.site_name, range(7))


def moved_scene_pair(name: str) -> Pair:
    scene = build_scene(SceneConfig(arm=name, base_pos=MOVED_POS, base_quat=MOVED_QUAT))
    model = compile_scene(scene.root)
    qadr = [model.joint(j).qposadr[0] for j in scene.names.joints]
    pin_model = pinocchio_model(name, base_pose=scene.names.base_pose)
    return Pair(name, model, pin_model, scene.names.site, qadr)


@pytest.fixture(scope="module", params=ARMS)
def pair(request) -> Pair:
    return arm_pair(request.param)


@pytest.fixture(scope="module", params=ARMS)
def moved_pair(request) -> Pair:
    return moved_scene_pair(request.param)


@pytest.fixture(scope="module", params=ARMS)
def offset_file_pair(request, tmp_path_factory) -> Pair:
    """The arm file with its root body moved, the case pinocchio's parser gets wrong."""
    spec = arm_spec(request.param)
    text = spec.xml_path.read_text()
    moved = text.replace(
        '<body name="link0" ',
        '<body name="link0" pos="0.1 0.2 0.4" quat="0.9238795 0 0 0.3826834" ',
        1,
    )
    assert moved != text
    path = tmp_path_factory.mktemp(request.param) / f"{request.param}_offset.xml"
    path.write_text(moved)
    model = mujoco.MjModel.from_xml_path(str(path))
    return Pair(request.param, model, pinocchio_model_from_mjcf(path), spec.site_name, range(7))


def check_kinematics(p: Pair, seed: int) -> None:
    jac_mj = np.zeros((6, 7))
    jacp, jacr = np.zeros((3, p.mj.nv)), np.zeros((3, p.mj.nv))
    for q in p.configs(seed):
        p.set(q)
        pin.computeJointJacobians(p.pin, p.pind, q)
        pin.updateFramePlacements(p.pin, p.pind)
        placement = p.pind.oMf[p.frame]
        np.testing.assert_allclose(placement.translation, p.mjd.site_xpos[p.site], atol=TOL)
        np.testing.assert_allclose(
            placement.rotation, p.mjd.site_xmat[p.site].reshape(3, 3), atol=TOL
        )
        mujoco.mj_jacSite(p.mj, p.mjd, jacp, jacr, p.site)
        jac_mj[:3], jac_mj[3:] = jacp[:, p.qadr], jacr[:, p.qadr]
        jac_pin = pin.getFrameJacobian(p.pin, p.pind, p.frame, LWA)
        np.testing.assert_allclose(jac_pin, jac_mj, atol=TOL)


def check_dynamics(p: Pair, seed: int) -> None:
    rng = np.random.default_rng(seed + 1000)
    full = np.zeros((p.mj.nv, p.mj.nv))
    for q in p.configs(seed, n=25):
        p.set(q)
        gravity = pin.computeGeneralizedGravity(p.pin, p.pind, q)
        np.testing.assert_allclose(gravity, p.mjd.qfrc_bias[p.qadr], atol=TOL)
        mujoco.mj_fullM(p.mj, p.mjd, full)
        mass = pin.crba(p.pin, p.pind, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        np.testing.assert_allclose(mass, full[np.ix_(p.qadr, p.qadr)], atol=TOL)
        # Coriolis and centrifugal terms too: rnea(q, v, 0) = MuJoCo's bias force at (q, v).
        v = rng.normal(0.0, 1.0, 7)
        p.set(q, v)
        bias = pin.rnea(p.pin, p.pind, q, v, np.zeros(7))
        np.testing.assert_allclose(bias, p.mjd.qfrc_bias[p.qadr], atol=TOL)


def test_attachment_site_is_a_frame(pair) -> None:
    frame = pair.pin.frames[pair.frame]
    assert frame.type == pin.FrameType.OP_FRAME
    assert frame.parentJoint == pair.pin.getJointId("joint7")
    assert [pair.pin.names[i] for i in range(1, 8)] == [f"joint{i}" for i in range(1, 8)]


def test_limits_and_armature_match(pair) -> None:
    spec = arm_spec(pair.arm)
    np.testing.assert_allclose(pair.pin.lowerPositionLimit, pair.mj.jnt_range[:, 0])
    np.testing.assert_allclose(pair.pin.upperPositionLimit, pair.mj.jnt_range[:, 1])
    np.testing.assert_allclose(pair.pin.armature, pair.mj.dof_armature)
    assert np.all(pair.pin.armature > 0)  # so the mass-matrix test covers it
    np.testing.assert_allclose(pair.pin.velocityLimit, spec.velocity_limits)


def test_forward_kinematics_and_jacobian(pair) -> None:
    check_kinematics(pair, seed=0)


def test_gravity_mass_matrix_and_bias(pair) -> None:
    check_dynamics(pair, seed=1)


def test_mass_matrix_includes_armature(pair) -> None:
    """Without the armature on its diagonal, pinocchio's mass matrix would not match."""
    q = pair.configs(seed=2, n=1)[0]
    pair.set(q)
    full = np.zeros((7, 7))
    mujoco.mj_fullM(pair.mj, pair.mjd, full)
    with_armature = pin.crba(pair.pin, pair.pind, q)
    np.testing.assert_allclose(np.diag(with_armature), np.diag(full), atol=TOL)
    stripped = pin.Model(pair.pin)
    stripped.armature = np.zeros(7)
    bare = pin.crba(stripped, stripped.createData(), q)
    np.testing.assert_allclose(np.diag(full) - np.diag(bare), pair.mj.dof_armature, atol=TOL)


def test_base_placement_from_the_file(offset_file_pair) -> None:
    """A root body that is not at the origin of its file ends up where MuJoCo puts it."""
    p = offset_file_pair
    p.set(np.zeros(7))
    pin.framesForwardKinematics(p.pin, p.pind, np.zeros(7))
    base = p.pind.oMf[p.pin.getFrameId("link0")]
    np.testing.assert_allclose(base.translation, [0.1, 0.2, 0.4], atol=TOL)
    link0 = p.mj.body("link0").id
    np.testing.assert_allclose(base.rotation, p.mjd.xmat[link0].reshape(3, 3), atol=TOL)
    check_kinematics(p, seed=3)


def test_base_placement_in_a_moved_scene(moved_pair) -> None:
    """An arm attached at a tilted, shifted base in a composed scene matches pinocchio."""
    p = moved_pair
    pin.framesForwardKinematics(p.pin, p.pind, np.zeros(7))
    base = p.pind.oMf[p.pin.getFrameId("link0")]
    np.testing.assert_allclose(base.translation, MOVED_POS, atol=TOL)
    check_kinematics(p, seed=4)
    check_dynamics(p, seed=5)


def test_moved_base_changes_the_model(moved_pair) -> None:
    """Guard against a vacuous comparison: the default placement would not match the scene."""
    p = moved_pair
    default = pinocchio_model(p.arm)
    data = default.createData()
    q = p.configs(seed=6, n=1)[0]
    p.set(q)
    pin.framesForwardKinematics(default, data, q)
    assert np.linalg.norm(data.oMf[p.frame].translation - p.mjd.site_xpos[p.site]) > 0.1
    gravity = pin.computeGeneralizedGravity(default, data, q)
    assert np.abs(gravity - p.mjd.qfrc_bias[p.qadr]).max() > 0.1


def test_pinocchio_models_are_independent() -> None:
    a = pinocchio_model("kuka")
    a.armature = np.zeros(7)
    assert np.all(pinocchio_model("kuka").armature > 0)


def test_bad_arguments() -> None:
    with pytest.raises(UnknownNameError, match="available: wam, kuka"):
        pinocchio_model("panda")
    with pytest.raises(ConfigError, match="base_pose must be"):
        pinocchio_model("wam", base_pose=(0, 0, 0))
    with pytest.raises(ConfigError, match="non-zero quaternion"):
        Pose(pos=np.zeros(3), quat=np.zeros(4))
    with pytest.raises(ConfigError, match="finite"):
        Pose(pos=[0, np.nan, 0])
    with pytest.raises(UnknownNameError, match="no body 'base'"):
        pinocchio_model_from_mjcf(arm_spec("wam").xml_path, root_body="base")


def test_se3_base_pose_equals_pose() -> None:
    pose = Pose(pos=MOVED_POS, quat=MOVED_QUAT)
    a = pinocchio_model("wam", base_pose=pose)
    b = pinocchio_model("wam", base_pose=pose.to_se3())
    np.testing.assert_allclose(a.jointPlacements[1].homogeneous, b.jointPlacements[1].homogeneous)
    back = Pose.from_se3(pose.to_se3())
    np.testing.assert_allclose(back.pos, pose.pos)
    np.testing.assert_allclose(np.abs(back.quat @ pose.quat), 1.0)
