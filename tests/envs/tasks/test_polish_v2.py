"""polish-v2: config checks, geometry draws, the force measurement and law, the criteria.

The force measurement is checked against known static loads in MuJoCo (a ball resting on
a tilted box; the arm's tool pressing under the admittance law); the tracker is fed
synthetic trajectories and force readings just inside and just outside each limit.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from envs.exceptions import ConfigError
from envs.robot.controller import WORKSPACES
from envs.robot.tool import ContactForce, ForceReading, ToolSpec
from envs.tasks.env import TaskEnv
from envs.tasks.force import ForceAdmittance, admittance_velocity
from envs.tasks.lasa_arm_v1 import PlanarPolicy
from envs.tasks.polish_geometry import draw_geometry
from envs.tasks.polish_v2 import PolishV2Config, PolishV2Tracker
from envs.tasks.registry import make_task

DT = 0.002


# ------------------------------------------------------------------ config and geometry
@pytest.mark.parametrize(
    ("overrides", "words"),
    [
        ({"force_band": 1.2}, "force_band"),
        ({"tilt_deg": [0.0, 40.0]}, "tilt_deg"),
        ({"spot_x": [0.6, 0.5]}, "spot_x"),
        ({"target_force": 80.0}, "compresses the tool"),
        ({"min_in_band": 0.0}, "min_in_band"),
        ({"n_eval_starts": 7}, "n_eval_starts"),
        ({"max_contact_loss": -0.1}, "max_contact_loss"),
        ({"no_such_key": 1}, "unknown config key"),
    ],
)
def test_bad_config_is_refused(overrides, words):
    with pytest.raises(ConfigError, match=words):
        make_task("polish-v2", "kuka", overrides)


def test_an_unlearnable_pattern_range_is_refused_naming_the_rule():
    with pytest.raises(ConfigError, match="kappa_max"):
        make_task("polish-v2", "kuka", {"semi_major": [0.02, 0.02], "aspect": [0.55, 0.55]})


def test_draws_are_deterministic_within_the_ranges_and_feasible_on_both_arms():
    c = PolishV2Config()
    tilts = []
    for seed in range(40):
        g = draw_geometry(c, seed)
        again = draw_geometry(c, seed)
        assert np.array_equal(g.pattern, again.pattern) and g.direction == again.direction
        tilts.append(math.degrees(g.tilt))
        assert 0.0 <= math.degrees(g.tilt) <= 20.0
        assert c.spot_x[0] <= g.spot[0] <= c.spot_x[1]
        assert c.spot_y[0] <= g.spot[1] <= c.spot_y[1]
        assert c.spot_z[0] <= g.spot[2] <= c.spot_z[1]
        assert c.semi_major[0] <= g.a <= c.semi_major[1]
        assert c.aspect[0] - 1e-12 <= g.b / g.a <= c.aspect[1] + 1e-12
        assert abs(float(g.normal @ g.e1)) < 1e-12 and abs(float(g.normal @ g.e2)) < 1e-12
        assert math.isclose(float(g.normal[2]), math.cos(g.tilt), abs_tol=1e-12)
        pts = np.vstack([g.pattern, g.box_corners(), g.eval_starts])
        for ws in WORKSPACES.values():
            assert np.all(ws.contains(pts))
        # learnable: polish-v1's rule
        assert c.teacher.speed <= c.gpmds.kappa_max * min(c.ds_gain * g.b, c.ds_max_speed)
        # the starts lie above the pattern plane, the approach is free
        assert np.all((g.eval_starts - g.attractor) @ g.normal > 0.02)
    assert max(tilts) > 15.0 and min(tilts) < 5.0  # the range is used
    assert len({draw_geometry(c, s).direction for s in range(40)}) == 2


def test_geometry_depends_on_the_seed_only_and_is_recorded():
    a = make_task("polish-v2", "wam", None, seed=3)
    b = make_task("polish-v2", "kuka", None, seed=3)
    assert np.array_equal(a.pattern, b.pattern)
    fixed = make_task("polish-v2", "kuka", {"geometry_seed": 3}, seed=11)
    assert np.array_equal(fixed.pattern, a.pattern)
    geo = fixed.geometry()
    assert geo["geometry_seed"] == 3 and 0.0 <= geo["tilt_deg"] <= 20.0
    assert geo["force"]["target_n"] == 10.0 and geo["force"]["tool_geom"] == "arm/tool_tip"
    assert not np.array_equal(make_task("polish-v2", "kuka", None, seed=4).pattern, a.pattern)


def test_planar_learners_run_in_the_surface_plane():
    task = make_task("polish-v2", "kuka", None, seed=2)
    for name in ("gpmds", "gmr", "none"):
        policy, _ = task.make_learner(name)
        assert isinstance(policy, PlanarPolicy)
        x = task.attractor + 0.03 * task.axes[0] + 0.04 * task.normal
        v = policy.velocity(x)
        assert v.shape == (3,) and abs(float(v @ task.normal)) < 1e-12
        assert float(v @ task.axes[0]) < 0  # the original DS: towards the spot, in-plane


# ------------------------------------------------------------------ force measurement and law
def test_contact_force_of_a_block_resting_on_a_tilted_box_is_its_weight():
    tilt = math.radians(15.0)
    mass = 0.5
    q = (math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0)
    xml = f"""<mujoco><option timestep="0.002"/><worldbody>
      <geom name="surface" type="box" size="0.2 0.2 0.01" quat="{" ".join(map(str, q))}"/>
      <body pos="0 0 0.03"><freejoint/>
        <geom name="block" type="box" size="0.02 0.02 0.01" mass="{mass}" friction="1 0.005 0.0001"
              quat="{" ".join(map(str, q))}" solimp="0.1 0.95 0.001 0.5 2"/>
      </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    r = ContactForce(m, d, "block", "surface").read()
    g = 9.81 * mass
    assert r.n_contacts >= 2  # the forces of every contact of the pair are summed
    assert r.normal == pytest.approx(g * math.cos(tilt), rel=0.01)
    np.testing.assert_allclose(r.vector, [0.0, 0.0, g], atol=0.02 * g)  # holds the block up
    assert r.point[2] < d.qpos[2]  # the contact is under the block


def test_admittance_sign_and_clipping():
    kw = {"target": 10.0, "gain": 0.002, "approach_speed": 0.03, "max_in": 0.05, "max_out": 0.04}
    assert admittance_velocity(0.0, False, **kw) == -0.03  # approach
    assert admittance_velocity(5.0, True, **kw) == pytest.approx(-0.01)  # press harder: in
    assert admittance_velocity(15.0, True, **kw) == pytest.approx(0.01)  # too hard: out
    assert admittance_velocity(10.0, True, **kw) == 0.0
    assert admittance_velocity(100.0, True, **kw) == 0.04  # clipped out
    kw["target"] = 100.0
    assert admittance_velocity(0.0, True, **kw) == -0.05  # clipped in


def test_the_law_replaces_only_the_normal_component():
    n = np.array([0.0, math.sin(0.3), math.cos(0.3)])
    sensor = SimpleNamespace(read=lambda: ForceReading(4.0, np.zeros(3), np.zeros(3), 1))
    law = ForceAdmittance(
        sensor, n, target=10.0, gain=0.002, approach_speed=0.03, max_in=0.05, max_out=0.05
    )
    v = np.array([0.05, 0.02, -0.3])
    out = law.command(v)
    assert float(out @ n) == pytest.approx(-0.012)
    np.testing.assert_allclose(out - float(out @ n) * n, v - float(v @ n) * n, atol=1e-15)


@pytest.mark.parametrize("mode", ["position", "torque"])
def test_the_tool_presses_with_the_target_force_under_the_law(mode):
    task = make_task("polish-v2", "kuka", {"control_mode": mode, "stall_time": 10.0}, seed=5)
    env = TaskEnv(task, seed=5)
    env.reset(task.attractor + 0.02 * task.normal)
    forces = []
    for _ in range(int(2.5 / DT)):
        env.step(np.zeros(3))
        forces.append(env.law.force)
    late = np.array(forces[-250:])
    assert env.law.in_contact
    assert abs(late.mean() - 10.0) < 0.3 and late.std() < 0.3
    # the spring's compression carries the force: F = k * compression (+- the tool's weight)
    j = env.model.joint("arm/tool_slide")
    compression = -float(env.data.qpos[j.qposadr[0]])
    assert compression * ToolSpec().stiffness == pytest.approx(late.mean(), abs=1.5)


# ------------------------------------------------------------------ success criteria
def _task(**overrides):
    return make_task("polish-v2", "kuka", overrides or None, seed=0)


def _drive(task, *, loss=0.0, out_frac=0.0, cycles=5):
    """Feed the tracker the pattern at the teacher's speed with force readings.

    Each cycle: the force is 10 N but at 15 N (outside +-30%) for ``out_frac`` of the
    cycle's time, and the contact is lost for ``loss`` s in the middle of the cycle.
    """
    reading = SimpleNamespace(reading=ForceReading(10.0, np.zeros(3), np.zeros(3), 1))
    tr = PolishV2Tracker(task, reading)
    pts = task.pattern
    seg = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
    period = float(seg.sum()) / task.config.teacher.speed
    steps = round(period / DT)
    t = 0.0
    for k in range(int(task.config.transient_time / DT)):  # before counting: at the start
        t = (k + 1) * DT
        tr.update(t, pts[0], np.zeros(3), False)
    for _ in range(cycles):
        for i in range(steps):
            t += DT
            frac = i / steps
            x = pts[int(frac * len(pts)) % len(pts)]
            f = 15.0 if frac < out_frac else 10.0
            touch = not (0.5 <= frac < 0.5 + loss / period)
            reading.reading = ForceReading(
                f if touch else 0.0, np.zeros(3), np.zeros(3), int(touch)
            )
            tr.update(t, x, np.zeros(3), False)
            if tr.done:
                return tr
    return tr


def test_a_clean_pressed_cycle_succeeds():
    tr = _drive(_task())
    assert tr.success
    m = tr.metrics()
    assert m["force_error_mean_n"] == pytest.approx(0.0) and m["out_of_contact_s"] == 0.0


@pytest.mark.parametrize(("out_frac", "ok"), [(0.18, True), (0.22, False)])
def test_force_band_time_at_its_boundary(out_frac, ok):
    tr = _drive(_task(), out_frac=out_frac)
    assert tr.success is ok
    if not ok:
        assert tr.cycles and tr.cycles[-1]["in_band_fraction"] < 0.8
        assert tr.metrics()["force_error_max_n"] == pytest.approx(5.0)


@pytest.mark.parametrize(("loss", "ok"), [(0.096, True), (0.106, False)])
def test_contact_loss_at_its_boundary(loss, ok):
    tr = _drive(_task(), loss=loss)
    assert tr.success is ok
    assert tr.metrics()["out_of_contact_s"] > 0.0


def test_a_lifted_tool_out_of_contact_fails_and_arm_contact_ends_the_episode():
    task = _task()
    tr = PolishV2Tracker(task, None)  # no force at all: never in contact
    for k in range(int(12.0 / DT)):
        tr.update((k + 1) * DT, task.pattern[k % 360], np.zeros(3), False)
    assert not tr.success
    tr.update(12.1, task.pattern[0], np.zeros(3), True)
    assert tr.done and not tr.success and tr.failure == "arm contact"


def test_config_is_a_frozen_dataclass_of_the_task():
    c = make_task("polish-v2").config
    assert dataclasses.is_dataclass(c) and c.target_force == 10.0 and c.force_band == 0.3
