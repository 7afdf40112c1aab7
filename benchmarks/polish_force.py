#!/usr/bin/env python3
"""Force tracking of polish-v2 in both controller modes, on both arms.

For each arm and mode: the polish-v2 geometry of a seed, the tool started 2 cm above the
spot, then driven along the pattern by the scripted teacher's pursuit of the intent (the
in-plane motion; the force admittance sets the normal one) for ``--time`` seconds.
Measured from ``--settle`` s on: the normal force's mean and max error against the target,
its standard deviation (ripple), the time out of contact, and the arm's own deflection
along the normal (the controller's reference minus the actual end effector: how far the
inner motion loop gives way under the contact force).

Usage:
    python benchmarks/polish_force.py [--seeds 0,1,2] [--time 8] [--settle 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
os.environ.setdefault("MUJOCO_GL", "disable")


def measure(arm: str, mode: str, seed: int, duration: float, settle: float) -> dict[str, float]:
    """One arm, mode and seed: the force and deflection figures (see the module doc)."""
    from envs.tasks.env import TaskEnv
    from envs.tasks.registry import make_task

    task = make_task("polish-v2", arm, {"control_mode": mode, "stall_time": 100.0}, seed=seed)
    env = TaskEnv(task, seed=seed)
    env.reset(task.attractor + 0.02 * task.normal)
    path = task.intent(task.attractor).path
    speed = task.config.teacher.speed
    dt = env.controller.config.control_dt
    forces, contact, deflection = [], [], []
    n = task.normal
    for k in range(int(duration / dt)):
        x = env.ee_position
        v = (
            path.pursuit_velocity(x, speed, task.config.teacher.lookahead)
            if k * dt > 1.5
            else 0 * x
        )
        env.step(np.clip(v, -1.0, 1.0))
        if (k + 1) * dt >= settle:
            forces.append(env.law.force)
            contact.append(env.law.in_contact)
            ref = env.controller.reference_position
            deflection.append(float((env.ee_position - ref) @ n))
    f = np.array(forces)
    target = task.config.target_force
    return {
        "force_error_mean_n": float(np.mean(np.abs(f - target))),
        "force_error_max_n": float(np.max(np.abs(f - target))),
        "force_std_n": float(np.std(f)),
        "out_of_contact_s": float((~np.array(contact)).sum() * dt),
        "deflection_mm": float(np.mean(deflection) * 1e3),
        "tilt_deg": float(np.degrees(task.drawn.tilt)),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--time", type=float, default=8.0)
    ap.add_argument("--settle", type=float, default=3.0)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    rows = []
    print(
        "| arm | mode | seeds | force error mean [N] | force error max [N] | ripple (std) [N] "
        "| out of contact [s] | arm deflection [mm] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for arm in ("wam", "kuka"):
        for mode in ("position", "torque"):
            ms = [measure(arm, mode, s, a.time, a.settle) for s in seeds]
            row = {
                "arm": arm,
                "mode": mode,
                "seeds": seeds,
                "force_error_mean_n": float(np.mean([m["force_error_mean_n"] for m in ms])),
                "force_error_max_n": float(np.max([m["force_error_max_n"] for m in ms])),
                "force_std_n": float(np.mean([m["force_std_n"] for m in ms])),
                "out_of_contact_s": float(np.sum([m["out_of_contact_s"] for m in ms])),
                "deflection_mm": float(np.mean([m["deflection_mm"] for m in ms])),
            }
            rows.append(row)
            print(
                f"| {arm} | {mode} | {len(seeds)} | {row['force_error_mean_n']:.3f} "
                f"| {row['force_error_max_n']:.3f} | {row['force_std_n']:.3f} "
                f"| {row['out_of_contact_s']:.3f} | {row['deflection_mm']:.2f} |",
                flush=True,
            )
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
