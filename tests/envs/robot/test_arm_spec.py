"""One frozen record per arm (ArmSpec): every arm list comes from the registry, and each
record's collision geoms are its MJCF's collision class and the geoms the checks use."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import envs.robot.arms as arms_module
from envs.exceptions import ConfigError, NotFoundError, UnknownNameError
from envs.robot.arms import (
    ARM_SPECS,
    ARMS,
    ArmSpec,
    arm_names,
    arm_spec,
    read_mjcf_arm,
)
from envs.robot.scene import SceneConfig, build_scene, scene_names
from envs.robot.workspace import WORKSPACES, WorkspaceBox

AVAILABLE = "available: " + ", ".join(ARMS)


@pytest.fixture(params=ARMS)
def spec(request) -> ArmSpec:
    return ARM_SPECS[request.param]


@pytest.fixture
def third_arm(monkeypatch) -> str:
    """The registry with a third record (a renamed copy of the KUKA's): what adding an arm is."""
    extra = dataclasses.replace(ARM_SPECS["kuka"], name="kuka-b")
    specs = {**ARM_SPECS, extra.name: extra}
    monkeypatch.setattr(arms_module, "ARM_SPECS", arms_module._registry(tuple(specs.values())))
    monkeypatch.setattr(arms_module, "ARMS", tuple(specs))
    return extra.name


# ------------------------------------------------------------------ the registry
def test_the_registry_holds_one_frozen_record_per_arm() -> None:
    assert ARMS == ("wam", "kuka") == arm_names() == tuple(ARM_SPECS)
    for name, record in ARM_SPECS.items():
        assert record.name == name
        assert arm_spec(name) is record  # one shared record, not a copy per call
        with pytest.raises(dataclasses.FrozenInstanceError):
            record.home_q = np.zeros(7)  # type: ignore[misc]
        with pytest.raises(ValueError, match="read-only"):
            record.joint_limits[0, 0] = 0.0
    with pytest.raises(TypeError):
        ARM_SPECS["ur5"] = ARM_SPECS["kuka"]  # type: ignore[index]


def test_the_records_hold_the_arm_facts() -> None:
    wam, kuka = ARM_SPECS["wam"], ARM_SPECS["kuka"]
    assert wam.workspace == WorkspaceBox(center=(0.56, 0.0, 0.32), half_size=(0.15, 0.20, 0.15))
    assert kuka.workspace == WorkspaceBox(center=(0.58, 0.0, 0.30), half_size=(0.12, 0.20, 0.13))
    links = tuple(f"link{i}" for i in range(8))
    assert wam.body_names == kuka.body_names == links
    assert kuka.collision_geoms == tuple(f"{b}_collision" for b in links)
    # The WAM's link4 has two collision geoms (the elbow housing and the forearm stub).
    assert wam.collision_geoms == (
        *(f"link{i}_collision" for i in range(5)),
        "link4_collision2",
        *(f"link{i}_collision" for i in range(5, 8)),
    )
    for record in (wam, kuka):
        assert record.collision_class == "collision"
        assert record.xml_path.parent.name == record.name


def test_duplicate_records_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"\['kuka'\] are given more than once"):
        arms_module._registry((ARM_SPECS["kuka"], ARM_SPECS["wam"], ARM_SPECS["kuka"]))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"name": "wam,kuka"}, "ArmSpec.name must be letters"),
        ({"home_q": (0.0, 3.0, 0.0, 2.0, 0.0, 0.4, 0.0)}, "must lie inside joint_limits"),
        ({"joint_limits": np.array([(1.0, -1.0)] * 7)}, "lower < upper"),
        ({"velocity_limits": np.zeros(7)}, "velocity_limits must be positive"),
        ({"workspace": ((0.5, 0, 0.3), (0.1, 0.1, 0.1))}, "must be an envs.robot.workspace"),
        ({"collision_geoms": ()}, "collision_geoms must be a non-empty tuple"),
        ({"collision_geoms": ("a", "a")}, r"names \['a'\] more than once"),
        ({"base_body": "base"}, "base_body 'base' is not one of the bodies"),
        ({"actuator_names": ("actuator1",)}, "7 joints but 1 actuators"),
    ],
)
def test_bad_records_are_refused(change, message) -> None:
    with pytest.raises(ConfigError, match=message):
        dataclasses.replace(ARM_SPECS["wam"], **change)


def test_the_registry_loads_no_simulator() -> None:
    code = (
        "import sys\n"
        "from envs.robot.arms import ARM_SPECS, arm_names\n"
        "assert arm_names() == ('wam', 'kuka') and ARM_SPECS['wam'].collision_geoms\n"
        "for name in ('mujoco', 'pinocchio', 'dm_control'):\n"
        "    assert name not in sys.modules, name + ' imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ------------------------------------------------------------------ every arm list
def test_every_arm_list_is_the_registry() -> None:
    from envs.cli import build_parser
    from envs.robot.controller import WORKSPACES as CONTROLLER_WORKSPACES
    from envs.sweep.spec import SweepSpec, spec_from_dict, suite_spec
    from envs.tasks.registry import all_names, get

    assert CONTROLLER_WORKSPACES is WORKSPACES
    assert tuple(WORKSPACES) == ARMS and len(WORKSPACES) == len(ARMS)
    for name, record in ARM_SPECS.items():
        assert WORKSPACES[name] is record.workspace
    assert SweepSpec().arms == suite_spec().arms == spec_from_dict({}).arms == ARMS
    for task in all_names():
        assert get(task).arms == ARMS
        assert get(task).default_arm in ARMS
    args = build_parser().parse_args(["suite"])
    assert tuple(args.arms.split(",")) == ARMS


def test_a_new_record_reaches_every_arm_list(third_arm, capsys) -> None:
    from envs.cli import build_parser
    from envs.sweep.spec import SweepSpec, spec_from_dict, suite_spec

    names = ("wam", "kuka", third_arm)
    assert arm_names() == names
    assert tuple(WORKSPACES) == names and WORKSPACES[third_arm] is arm_spec(third_arm).workspace
    assert SweepSpec().arms == suite_spec().arms == spec_from_dict({}).arms == names
    parser = build_parser()
    assert tuple(parser.parse_args(["suite"]).arms.split(",")) == names
    with pytest.raises(SystemExit):
        parser.parse_args(["suite", "--help"])
    assert "comma-separated arms (default wam,kuka,kuka-b)" in " ".join(
        capsys.readouterr().out.split()
    )
    # A scene of the new arm is named from its record.
    assert scene_names(SceneConfig(arm=third_arm)).arm_collision_geoms == tuple(
        "arm/" + g for g in ARM_SPECS["kuka"].collision_geoms
    )
    with pytest.raises(UnknownNameError, match=f"available: wam, kuka, {third_arm}$"):
        arm_spec("ur5")


def test_an_unknown_arm_lists_the_registry() -> None:
    from envs.sweep.spec import SweepSpec, plan
    from envs.tasks.registry import make_task

    with pytest.raises(UnknownNameError, match=f"unknown arm 'ur5'; {AVAILABLE}$"):
        arm_spec("ur5")
    with pytest.raises(UnknownNameError, match=f"unknown arm 'ur5'; {AVAILABLE}$"):
        SceneConfig(arm="ur5")
    with pytest.raises(UnknownNameError, match=f"unknown arm 'ur5'; {AVAILABLE}$"):
        WORKSPACES["ur5"]
    assert WORKSPACES.get("ur5") is None and "ur5" not in WORKSPACES
    with pytest.raises(UnknownNameError, match=f"unknown arm 'ur5'; {AVAILABLE}$"):
        plan(SweepSpec(tasks=("polish-v1",), arms=("kuka", "ur5"), seeds=(0,)))
    with pytest.raises(
        UnknownNameError, match=f"unknown arm 'ur5' for task polish-v1; {AVAILABLE}"
    ):
        make_task("polish-v1", "ur5")


# ------------------------------------------------------------------ collision geoms
def test_collision_geoms_are_the_mjcf_collision_class(spec) -> None:
    """MuJoCo's own reading of the file (MjSpec resolves each geom's default class) agrees
    with the record, and in the compiled arm the collision class is exactly what collides."""
    mjspec = mujoco.MjSpec.from_file(str(spec.xml_path))
    by_class = [g.name for g in mjspec.geoms if g.classname.name == spec.collision_class]
    assert tuple(by_class) == spec.collision_geoms
    assert tuple(b.name for b in mjspec.bodies[1:]) == spec.body_names
    model = mujoco.MjModel.from_xml_path(str(spec.xml_path))
    ids = [model.geom(g).id for g in spec.collision_geoms]
    assert ids == sorted(ids)  # the file's order is the model's
    collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    assert set(np.flatnonzero(collides)) == set(ids)
    assert {int(model.geom_bodyid[i]) for i in ids} == {model.body(b).id for b in spec.body_names}


@pytest.mark.parametrize("arm", ARMS)
def test_collision_geoms_are_the_ones_the_checks_use(arm) -> None:
    """The IK's obstacle avoidance, the clearance and the contact check of a task with
    obstacles all take the arm side of their pairs from the record."""
    from envs.tasks.env import TaskEnv
    from envs.tasks.registry import make_task

    env = TaskEnv(make_task("reach-obstacle-v1", arm), seed=0)
    record = arm_spec(arm)
    names = env.names
    assert names.arm_collision_geoms == tuple(names.prefix + g for g in record.collision_geoms)
    assert names.arm_bodies == tuple(names.prefix + b for b in record.body_names)
    model = env.model
    ids = {model.geom(g).id for g in names.arm_collision_geoms}
    # The IK's collision limit: mink's geom_id_pairs, every (arm geom, table geom) pair that
    # mink keeps: it drops the geoms welded to the table's body (the world) and those of
    # the bodies whose parent is (link0 and link1), which cannot approach it.
    avoid = {model.geom(g).id for g in env.task.avoid_geoms(names)}
    assert all(model.geom_bodyid[g] == 0 for g in avoid)
    pairs = env.controller.ik.collision_limit.geom_id_pairs
    ik_arm = {a if b in avoid else b for a, b in pairs}
    weld = model.body_weldid
    fixed = {g for g in ids if weld[model.body_parentid[weld[model.geom_bodyid[g]]]] == 0}
    assert {model.geom(g).bodyid[0] for g in fixed} == {
        model.body(names.prefix + b).id for b in record.body_names[:2]
    }
    assert ik_arm == ids - fixed
    assert len(pairs) == len(ik_arm) * len(avoid)
    # The contact check's and the clearance's arm geoms.
    assert set(np.flatnonzero(env._is_arm)) == ids
    assert set(env._clearance_query._arm.tolist()) == ids


def test_read_mjcf_arm_follows_mjcf_class_rules(tmp_path: Path) -> None:
    path = tmp_path / "arm.xml"
    path.write_text(
        """<mujoco><default><default class="hit"><geom contype="1"/></default></default>
        <worldbody><body name="a" childclass="hit">
          <geom name="a1" size="0.1"/>
          <geom name="a_visual" class="main" size="0.1"/>
          <frame><body name="b"><geom name="b1" size="0.1"/></body></frame>
          <body name="c" childclass="main"><geom name="c_visual" size="0.1"/>
            <geom name="c1" class="hit" size="0.1"/></body>
        </body></worldbody></mujoco>"""
    )
    got = read_mjcf_arm(path, "hit")
    assert got == {"body_names": ("a", "b", "c"), "collision_geoms": ("a1", "b1", "c1")}
    mjspec = mujoco.MjSpec.from_file(str(path))  # MuJoCo agrees
    assert [g.name for g in mjspec.geoms if g.classname.name == "hit"] == ["a1", "b1", "c1"]


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('<body name="a"><geom size="0.1" class="collision"/></body>', "has no name"),
        ('<body name="a"><geom name="g" size="0.1"/></body>', "no geom of default class"),
        ('<body><geom name="g" size="0.1" class="collision"/></body>', "needs a name"),
        ('<include file="x.xml"/>', "has an <include>"),
        ("<body", "cannot read"),
    ],
)
def test_read_mjcf_arm_refuses_what_it_cannot_read(tmp_path: Path, body, message) -> None:
    path = tmp_path / "arm.xml"
    path.write_text(f"<mujoco><worldbody>{body}</worldbody></mujoco>")
    with pytest.raises(ConfigError, match=message):
        read_mjcf_arm(path)


def test_read_mjcf_arm_says_a_missing_file_is_missing(tmp_path: Path) -> None:
    with pytest.raises(NotFoundError, match=r"missing\.xml is missing"):
        read_mjcf_arm(tmp_path / "missing.xml")


def test_a_scene_names_the_record_geoms_under_its_prefix(spec) -> None:
    scene = build_scene(SceneConfig(arm=spec.name, prefix="robot"))
    assert scene.names.arm_collision_geoms == tuple("robot/" + g for g in spec.collision_geoms)
