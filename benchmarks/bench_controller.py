"""Measured quality of the Cartesian-velocity controller (envs.robot.controller).

For each arm and command mode, straight-line and circular end-effector velocity
profiles in the three planes (xy, xz, yz) of the documented workspace box
(``envs.robot.controller.WORKSPACES``):

- line: along the plane's diagonal, from 0.8 of one corner to 0.8 of the opposite one;
- circle: one turn around the box centre, radius 0.8 of the smaller half-size.

Every profile is an episode: reset to ``home``, a transit to the profile's start
(not measured), a rest, then the profile at ``--speed`` with a 0.1 s cosine ramp in
and out. Tracking is measured at full speed only (relative error is undefined at
zero speed):

- rel. velocity error per control step: ``|v_achieved - v_cmd| / |v_cmd|``, where
  ``v_achieved`` is the mean end-effector velocity over the step (median, p95);
- drift: the largest distance, over the profile, between the end effector and the
  integral of the commands since the profile started;
- timing, on this process: the IK (build + solve) per step, one MuJoCo ``mj_step``
  of the same scene timed side by side on a copy of the state, and the whole control
  step (IK + command + physics); the real-time factor is control_dt / step time.
  Times are the medians of the per-step samples.

Optional studies: ``--posture-sweep`` (tracking vs PostureTask cost) and
``--servo-sweep`` (position-mode servo designs).

Run: ``python benchmarks/bench_controller.py [--json PATH] [--arms kuka wam]
[--modes position torque] [--speed 0.15] [--posture-sweep] [--servo-sweep]``
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path

import mink
import mujoco
import numpy as np

from envs.robot.arms import ARMS
from envs.robot.controller import MODES, WORKSPACES, CartesianVelocityController, ControllerConfig
from envs.robot.scene import SceneConfig, build_scene, compile_scene

PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
RAMP = 0.1  # [s]
REST = 0.2  # [s]


def make_env(arm: str, config: ControllerConfig):
    """Compose the arm's scene (table included) and its controller."""
    scene = build_scene(SceneConfig(arm=arm))
    model = compile_scene(scene.root)
    data = mujoco.MjData(model)
    ctrl = CartesianVelocityController.from_scene(model, data, scene.names, config=config)
    return model, data, ctrl


def profile(kind: str, plane: str, arm: str, speed: float, dt: float):
    """The start point and the velocity command at each step of a profile.

    Returns:
        (start, shape (3,), [m]; velocities, shape (N, 3), [m/s]; full-speed mask (N,)).
    """
    box = WORKSPACES[arm]
    c = np.asarray(box.center)
    h = np.asarray(box.half_size)
    a, b = PLANES[plane]
    if kind == "line":
        start = c.copy()
        end = c.copy()
        start[[a, b]] -= 0.8 * h[[a, b]]
        end[[a, b]] += 0.8 * h[[a, b]]
        length = float(np.linalg.norm(end - start))
        u = (end - start) / length
        # s(t): ramp (cosine) to full speed, cruise, ramp down; total path = length.
        cruise = (length - speed * RAMP) / speed
        t_total = 2 * RAMP + cruise
        n = round(t_total / dt)
        t = (np.arange(n) + 0.5) * dt
        s_dot = np.full(n, speed)
        up = t < RAMP
        down = t > RAMP + cruise
        s_dot[up] = speed * 0.5 * (1 - np.cos(np.pi * t[up] / RAMP))
        s_dot[down] = speed * 0.5 * (1 + np.cos(np.pi * (t[down] - RAMP - cruise) / RAMP))
        return start, s_dot[:, None] * u, ~(up | down)
    radius = 0.8 * float(min(h[a], h[b]))
    start = c.copy()
    start[a] += radius
    omega = speed / radius
    turn = 2 * np.pi / omega
    t_total = turn + RAMP  # ramps eat half a ramp of angle each
    n = round(t_total / dt)
    t = (np.arange(n) + 0.5) * dt
    gain = np.ones(n)
    up = t < RAMP
    down = t > t_total - RAMP
    gain[up] = 0.5 * (1 - np.cos(np.pi * t[up] / RAMP))
    gain[down] = 0.5 * (1 + np.cos(np.pi * (t[down] - t_total + RAMP) / RAMP))
    phase = np.cumsum(gain) * dt * omega - 0.5 * gain * dt * omega
    vel = np.zeros((n, 3))
    vel[:, a] = -np.sin(phase) * speed * gain
    vel[:, b] = np.cos(phase) * speed * gain
    return start, vel, ~(up | down)


def transit(ctrl: CartesianVelocityController, target: np.ndarray, speed: float) -> None:
    """Drive the end effector to ``target`` (not measured), then rest."""
    dt = ctrl.config.control_dt
    for _ in range(int(4.0 / dt)):
        err = target - ctrl.ee_position
        dist = float(np.linalg.norm(err))
        if dist < 2e-4:
            break
        ctrl.step(err * min(speed / max(dist, 1e-9), 5.0))
    for _ in range(int(REST / dt)):
        ctrl.step(np.clip((target - ctrl.ee_position) * 5.0, -speed, speed))
    for _ in range(int(REST / dt)):
        ctrl.step(np.zeros(3))


def run_profile(model, data, ctrl, kind: str, plane: str, arm: str, speed: float) -> dict:
    """Run one profile episode and return its measured figures."""
    dt = ctrl.config.control_dt
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    ctrl.reset()
    start, vel, full = profile(kind, plane, arm, speed, dt)
    transit(ctrl, start, 0.15)
    shadow = mujoco.MjData(model)  # for the side-by-side mj_step timing
    offset0 = ctrl.ee_position - ctrl.commanded_position
    n = len(vel)
    rel = np.empty(n)
    drift = np.empty(n)
    ik = np.empty(n)
    step = np.empty(n)
    phys = np.empty(n)
    saturated = 0
    orient = 0.0
    pc = time.perf_counter
    for k in range(n):
        v = vel[k]
        t0 = pc()
        st = ctrl.step(v)
        t1 = pc()
        mujoco.mj_copyData(shadow, model, data)
        t2 = pc()
        mujoco.mj_step(model, shadow)
        t3 = pc()
        step[k] = t1 - t0
        phys[k] = t3 - t2
        ik[k] = st.ik_time
        speed_k = float(np.linalg.norm(v))
        rel[k] = st.velocity_error / speed_k if speed_k > 0 else np.nan
        drift[k] = float(np.linalg.norm(ctrl.ee_position - ctrl.commanded_position - offset0))
        saturated += st.saturated
        orient = max(orient, st.orientation_error)
        if not np.all(np.isfinite(st.achieved_velocity)):
            raise RuntimeError("non-finite velocity")
    r = rel[full]
    return {
        "arm": arm,
        "mode": ctrl.config.mode,
        "profile": f"{kind}-{plane}",
        "steps": int(n),
        "median_rel_error": float(np.median(r)),
        "p95_rel_error": float(np.percentile(r, 95)),
        "max_drift_m": float(drift.max()),
        "max_orientation_error_rad": float(orient),
        "saturated_steps": int(saturated),
        "ik_us": float(np.median(ik) * 1e6),
        "mj_step_us": float(np.median(phys) * 1e6),
        "control_step_us": float(np.median(step) * 1e6),
    }


def summarize(rows: list[dict], dt: float) -> list[dict]:
    out = []
    for arm in sorted({r["arm"] for r in rows}):
        for mode in MODES:
            sel = [r for r in rows if r["arm"] == arm and r["mode"] == mode]
            if not sel:
                continue
            ik = float(np.median([r["ik_us"] for r in sel]))
            mj = float(np.median([r["mj_step_us"] for r in sel]))
            st = float(np.median([r["control_step_us"] for r in sel]))
            out.append(
                {
                    "arm": arm,
                    "mode": mode,
                    "worst_median_rel_error": max(r["median_rel_error"] for r in sel),
                    "worst_p95_rel_error": max(r["p95_rel_error"] for r in sel),
                    "worst_drift_m": max(r["max_drift_m"] for r in sel),
                    "ik_us": ik,
                    "mj_step_us": mj,
                    "ik_over_mj_step": ik / mj,
                    "control_step_us": st,
                    "real_time_factor": dt / (st * 1e-6),
                }
            )
    return out


def print_table(rows: list[dict]) -> None:
    head = (
        f"{'arm':5} {'mode':8} {'profile':9} {'med err':>8} {'p95 err':>8} {'drift mm':>8} "
        f"{'ori mrad':>8} {'sat':>4} {'IK us':>6} {'mj us':>6} {'step us':>7} {'RTF':>5}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['arm']:5} {r['mode']:8} {r['profile']:9} {r['median_rel_error']:8.2%} "
            f"{r['p95_rel_error']:8.2%} {r['max_drift_m'] * 1e3:8.3f} "
            f"{r['max_orientation_error_rad'] * 1e3:8.3f} {r['saturated_steps']:4d} "
            f"{r['ik_us']:6.1f} {r['mj_step_us']:6.1f} {r['control_step_us']:7.1f} "
            f"{0.002 / (r['control_step_us'] * 1e-6):5.1f}"
        )


def print_summary(summary: list[dict]) -> None:
    print()
    head = (
        f"{'arm':5} {'mode':8} {'worst med':>9} {'worst p95':>9} {'drift mm':>8} "
        f"{'IK us':>6} {'mj us':>6} {'IK/mj':>6} {'step us':>7} {'RTF':>5}"
    )
    print(head)
    print("-" * len(head))
    for s in summary:
        print(
            f"{s['arm']:5} {s['mode']:8} {s['worst_median_rel_error']:9.2%} "
            f"{s['worst_p95_rel_error']:9.2%} {s['worst_drift_m'] * 1e3:8.3f} "
            f"{s['ik_us']:6.1f} {s['mj_step_us']:6.1f} {s['ik_over_mj_step']:6.1f} "
            f"{s['control_step_us']:7.1f} {s['real_time_factor']:5.1f}"
        )
    print(
        "targets: median rel. error <= 2% in the workspace; real-time factor >= 20 at "
        "500 Hz; IK within 10x of one mj_step"
    )


def posture_sweep(speed: float) -> list[dict]:
    """Tracking against the PostureTask cost (KUKA, torque mode, circle in xy)."""
    rows = []
    for cost in (0.0, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1, 1.0):
        model, data, ctrl = make_env("kuka", ControllerConfig(mode="torque", posture_cost=cost))
        for prof in (("circle", "xy"), ("line", "xz")):
            r = run_profile(model, data, ctrl, *prof, "kuka", speed)
            r["posture_cost"] = cost
            rows.append(r)
    print("\nPostureTask cost sweep (kuka, torque mode)")
    print(f"{'cost':>8} {'profile':9} {'med err':>8} {'p95 err':>8} {'drift mm':>8}")
    for r in rows:
        print(
            f"{r['posture_cost']:8.0e} {r['profile']:9} {r['median_rel_error']:8.2%} "
            f"{r['p95_rel_error']:8.2%} {r['max_drift_m'] * 1e3:8.3f}"
        )
    return rows


SERVO_DESIGNS = {
    "model gains, no feed-forward": dict(
        position_bandwidth=None, velocity_feedforward=False, bias_compensation=False
    ),
    "kp 2000 / kv 200, no feed-forward": dict(
        position_bandwidth=None,
        position_kp=2000.0,
        position_kv=200.0,
        velocity_feedforward=False,
        bias_compensation=False,
    ),
    "kp 2000 / kv 200 + feed-forward": dict(
        position_bandwidth=None, position_kp=2000.0, position_kv=200.0
    ),
    "inertia-scaled 30 rad/s + ff": dict(position_bandwidth=30.0),
    "inertia-scaled 60 rad/s + ff": dict(position_bandwidth=60.0),
    "inertia-scaled 120 rad/s + ff": dict(position_bandwidth=120.0),
    "inertia-scaled 60 rad/s, no ff": dict(
        position_bandwidth=60.0, velocity_feedforward=False, bias_compensation=False
    ),
}


def servo_sweep(arms: list[str], speed: float) -> list[dict]:
    """Position-mode servo designs on the circle in yz."""
    rows = []
    for arm in arms:
        for name, kw in SERVO_DESIGNS.items():
            model, data, ctrl = make_env(arm, ControllerConfig(mode="position", **kw))
            r = run_profile(model, data, ctrl, "circle", "yz", arm, speed)
            r["servo"] = name
            rows.append(r)
    print("\nPosition-mode servo designs (circle in yz)")
    print(f"{'arm':5} {'servo':36} {'med err':>8} {'p95 err':>8} {'drift mm':>8} {'sat':>4}")
    for r in rows:
        print(
            f"{r['arm']:5} {r['servo']:36} {r['median_rel_error']:8.2%} "
            f"{r['p95_rel_error']:8.2%} {r['max_drift_m'] * 1e3:8.3f} {r['saturated_steps']:4d}"
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=ARMS)
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    parser.add_argument("--speed", type=float, default=0.15, help="[m/s]")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--posture-sweep", action="store_true")
    parser.add_argument("--servo-sweep", action="store_true")
    args = parser.parse_args(argv)

    rows = []
    for arm in args.arms:
        for mode in args.modes:
            model, data, ctrl = make_env(arm, ControllerConfig(mode=mode))
            for kind in ("line", "circle"):
                for plane in PLANES:
                    rows.append(run_profile(model, data, ctrl, kind, plane, arm, args.speed))
    print_table(rows)
    dt = ControllerConfig().control_dt
    summary = summarize(rows, dt)
    print_summary(summary)
    result = {
        "benchmark": "controller-v1",
        "speed_m_s": args.speed,
        "workspaces": {a: asdict(WORKSPACES[a]) for a in args.arms},
        "config": asdict(ControllerConfig()),
        "rows": rows,
        "summary": summary,
        "versions": {
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
            "mink": getattr(mink, "__version__", "unknown"),
            "numpy": np.__version__,
        },
    }
    if args.posture_sweep:
        result["posture_sweep"] = posture_sweep(args.speed)
    if args.servo_sweep:
        result["servo_sweep"] = servo_sweep(args.arms, args.speed)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
