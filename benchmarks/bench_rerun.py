"""Cost of rerun logging (envs.outputs.rerun.RerunHook) on a scripted corrected run.

A stand-in for the task runner that exercises every hook method on a real scene: the
KUKA arm on the table with an obstacle box and a target (``envs.robot.scene``), the real
Cartesian-velocity controller (``envs.robot.controller``), a 3-D GP-MDS on the linear DS to the
target. Each episode starts at ``home``; LMDS drives at most 0.15 m/s towards the target;
in training episodes a scripted teacher takes over for a stretch of the path and pushes
the end effector up and sideways, its (x, v) pairs are added to GP-MDS after the
episode (``learning_update``); the last episode is an evaluation episode. Every control
step builds the :class:`envs.teaching.hooks.StepRecord` the runner would (with the GP-MDS
kappa and rotation angle at the end effector).

The same run is timed without a hook and with :class:`envs.outputs.rerun.RerunHook`
(alternating, ``--repeats`` times each, in one process); the figures are the medians.

Run: ``python benchmarks/bench_rerun.py [--episodes 4] [--steps 1000] [--every 10]
[--repeats 3] [--keep PATH.rrd]``
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from envs.robot.controller import CartesianVelocityController
from envs.robot.scene import BoxSpec, SceneConfig, TargetSpec, build_scene, compile_scene
from envs.teaching.hooks import NullHook, StepRecord
from lmds import GPMDS, LinearDS

GOAL = (0.62, 0.12, 0.22)  # [m]
MAX_SPEED = 0.15  # [m/s]


def make_setup(arm: str = "kuka") -> dict[str, Any]:
    """The scene, its model and data, the controller and a fresh GP-MDS."""
    config = SceneConfig(
        arm=arm,
        obstacles=(BoxSpec("obstacle", pos=(0.6, -0.05, 0.08), size=(0.04, 0.04, 0.08)),),
        targets=(TargetSpec("goal", pos=GOAL),),
    )
    scene = build_scene(config)
    model = compile_scene(scene.root)
    data = mujoco.MjData(model)
    ctrl = CartesianVelocityController.from_scene(model, data, scene.names)
    gp = GPMDS(
        LinearDS(np.asarray(GOAL), gain=1.5),
        lengthscale=0.04,
        min_attractor_distance=0.01,
        angle_tol=0.1,
        speed_tol=0.2,
    )
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, scene.names.keyframe)
    return {"scene": scene, "model": model, "data": data, "ctrl": ctrl, "gp": gp, "key": key}


def teacher_window(steps: int, phase: str) -> tuple[int, int]:
    """The control steps [start, stop) in which the scripted teacher drives."""
    if phase != "train":
        return (0, 0)
    return (steps // 4, steps // 4 + steps // 3)


def _cap(v: np.ndarray, vmax: float) -> np.ndarray:
    n = math.sqrt(float(v @ v))
    return v * (vmax / n) if n > vmax else v


def drive(
    hook: Any,
    *,
    episodes: int = 3,
    steps: int = 300,
    arm: str = "kuka",
    setup: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the scripted corrected run, calling ``hook`` as the task runner does.

    Args:
        hook: a :class:`envs.teaching.hooks.RunHook` (``NullHook()`` for none).
        episodes: episodes; all but the last are training episodes (teacher on).
        steps: control steps per episode.
        arm: ``"kuka"`` or ``"wam"``.
        setup: a :func:`make_setup` result to reuse (its GP-MDS is cleared first).

    Returns:
        The result document passed to ``run_end`` (with ``episodes`` and ``wall_s``).
    """
    s = make_setup(arm) if setup is None else setup
    model, data, ctrl, gp = s["model"], s["data"], s["ctrl"], s["gp"]
    gp.clear()
    goal = np.asarray(GOAL)
    region = (goal - np.array([0.25, 0.25, 0.05]), goal + np.array([0.05, 0.25, 0.2]))
    info = {
        "config": {"episodes": episodes, "steps": steps, "max_speed": MAX_SPEED},
        "targets": [list(GOAL)],
        "goal": list(GOAL),
        "pattern": [
            list(goal + [0.0, 0.1 * math.cos(a), 0.1 * math.sin(a)])
            for a in np.linspace(0, 2 * math.pi, 33)
        ],
    }
    t0 = time.perf_counter()
    hook.run_start("scripted-reach", arm, model, data, info)
    summaries = []
    for ep in range(episodes):
        phase = "train" if ep < episodes - 1 else "eval"
        mujoco.mj_resetDataKeyframe(model, data, s["key"])
        mujoco.mj_forward(model, data)
        ctrl.reset()
        hook.episode_start(ep, phase, data)
        corrections_x, corrections_v = [], []
        errors = []
        x = ctrl.ee_position.copy()
        success = False
        window = teacher_window(steps, phase)
        for k in range(steps):
            v_lmds = _cap(gp.velocity(x), MAX_SPEED)
            teacher = window[0] <= k < window[1]
            if teacher:
                v_cmd = _cap(v_lmds + np.array([0.0, 0.08, 0.1]), MAX_SPEED)
                corrections_x.append(x.copy())
                corrections_v.append(v_cmd.copy())
            else:
                v_cmd = v_lmds
            status = ctrl.step(v_cmd)
            x = ctrl.ee_position.copy()
            theta, kappa = gp.parameters(x)
            speed = math.sqrt(float(v_cmd @ v_cmd))
            err = float(np.linalg.norm(status.achieved_velocity - v_cmd)) / max(speed, 1e-6)
            errors.append(err)
            success = success or float(np.linalg.norm(x - goal)) < 0.02
            record = StepRecord(
                episode=ep,
                phase=phase,
                time=(k + 1) * ctrl.config.control_dt,
                ee_position=x,
                ee_velocity=status.achieved_velocity,
                commanded_velocity=v_cmd,
                lmds_velocity=v_lmds,
                tracking_error=err,
                teacher_active=teacher,
                kappa=float(kappa),
                rotation_angle=float(np.linalg.norm(theta)),
                success=success,
                contact=False,
            )
            hook.step(record, data)
        if corrections_x:
            gp.add_demonstration(np.array(corrections_x), np.array(corrections_v))
            hook.learning_update(ep, gp, region)
        summary = {
            "episode": ep,
            "phase": phase,
            "success": success,
            "corrections": len(corrections_x),
            "points_kept": gp.n_points,
            "tracking_error_median": float(np.median(errors)),
        }
        summaries.append(summary)
        hook.episode_end(ep, phase, summary)
    wall = time.perf_counter() - t0
    result = {
        "task": "scripted-reach",
        "arm": arm,
        "seed": 0,
        "converged": summaries[-1]["success"],
        "episodes_to_convergence": next(
            (s["episode"] + 1 for s in summaries if s["success"]), None
        ),
        "points_kept": gp.n_points,
        "episodes": summaries,
        "wall_s": wall,
    }
    hook.run_end(result)
    return result


def main() -> None:
    """Time the scripted run with and without the hook and print the figures."""
    from envs.outputs.rerun import RerunHook

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--steps", type=int, default=1000, help="control steps per episode")
    p.add_argument("--every", type=int, default=10, help="RerunHook(every=...)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--arm", default="kuka")
    p.add_argument("--keep", metavar="PATH.rrd", help="also keep one recording here")
    args = p.parse_args()

    setup = make_setup(args.arm)
    kw = {"episodes": args.episodes, "steps": args.steps, "setup": setup}
    drive(NullHook(), **kw)  # warm-up (imports, caches)
    base, logged, sizes = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            t = time.perf_counter()
            drive(NullHook(), **kw)
            base.append(time.perf_counter() - t)
            path = Path(tmp) / f"run{i}.rrd"
            t = time.perf_counter()
            drive(RerunHook(path, every=args.every), **kw)
            logged.append(time.perf_counter() - t)
            sizes.append(path.stat().st_size)
        if args.keep:
            drive(RerunHook(args.keep, every=args.every), **kw)
    steps = args.episodes * args.steps
    b, w = statistics.median(base), statistics.median(logged)
    print(
        f"scripted run: {args.arm}, {args.episodes} episodes x {args.steps} control steps "
        f"({steps} steps, {args.episodes - 1} learning updates), every={args.every}, "
        f"{args.repeats} repeats (medians)"
    )
    print(f"  without hook : {b:.3f} s  ({b / steps * 1e6:.1f} us/step)")
    print(f"  with RerunHook: {w:.3f} s  ({w / steps * 1e6:.1f} us/step)")
    print(f"  ratio         : {w / b:.2f}x   (file {statistics.median(sizes) / 1e6:.2f} MB)")
    print(f"  all samples [s]: without {[round(x, 3) for x in base]}")
    print(f"                   with    {[round(x, 3) for x in logged]}")


if __name__ == "__main__":
    main()
