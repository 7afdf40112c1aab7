"""Plot each arm's reachable end-effector points and the box the tasks use.

Samples joint space uniformly inside the joint limits (seeded generator), computes the
``attachment_site`` position with MuJoCo, and draws, for each arm, a side view (x-z)
and a top view (x-y) of:

- every reachable flange position (grey),
- the positions reached with the flange pointing down within ``--tilt`` of the
  ``home`` orientation (blue): the orientation the controller holds by default,
- the documented tracking box ``envs.robot.controller.WORKSPACES[arm]`` (red) and the home
  end-effector position (black cross).

Run: ``python benchmarks/workspace.py [--samples N] [--seed S] [--out docs/workspace.png]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.patches import Rectangle

from envs.robot.arms import ARMS, arm_spec
from envs.robot.controller import WORKSPACES

ROOT = Path(__file__).resolve().parent.parent


def sample_workspace(
    arm: str, samples: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample flange positions of an arm.

    Args:
        arm: One of ``envs.robot.arms.ARMS``.
        samples: Number of joint configurations.
        rng: Random generator.

    Returns:
        (positions, shape (N, 3), [m]; tilt from the home orientation, shape (N,),
        [rad]; home flange position, shape (3,), [m]).
    """
    spec = arm_spec(arm)
    model = mujoco.MjModel.from_xml_path(str(spec.scene_path))
    data = mujoco.MjData(model)
    site = model.site(spec.site_name).id
    qadr = np.array([model.joint(j).qposadr[0] for j in spec.joint_names])
    data.qpos[qadr] = spec.home_q
    mujoco.mj_kinematics(model, data)
    home_pos = data.site_xpos[site].copy()
    home_z = data.site_xmat[site].reshape(3, 3)[:, 2].copy()
    lo, hi = spec.joint_limits[:, 0], spec.joint_limits[:, 1]
    qs = rng.uniform(lo, hi, size=(samples, len(lo)))
    pos = np.empty((samples, 3))
    tilt = np.empty(samples)
    for i, q in enumerate(qs):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        pos[i] = data.site_xpos[site]
        z = data.site_xmat[site].reshape(3, 3)[:, 2]
        tilt[i] = np.arccos(np.clip(z @ home_z, -1.0, 1.0))
    return pos, tilt, home_pos


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=150000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tilt", type=float, default=0.25, help="[rad]")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "workspace.png")
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    fig, axes = plt.subplots(len(ARMS), 2, figsize=(10, 4.6 * len(ARMS)), dpi=70)
    for row, arm in enumerate(ARMS):
        pos, tilt, home = sample_workspace(arm, args.samples, rng)
        above = pos[:, 2] > 0.0  # the table top is z = 0
        down = above & (tilt < args.tilt)
        box = WORKSPACES[arm]
        for col, (i, j, name) in enumerate(((0, 2, "side view (x-z)"), (0, 1, "top view (x-y)"))):
            ax = axes[row, col]
            ax.scatter(
                pos[above, i],
                pos[above, j],
                s=0.3,
                c="0.75",
                label="reachable, z > 0",
                rasterized=True,
            )
            ax.scatter(
                pos[down, i],
                pos[down, j],
                s=1.0,
                c="tab:blue",
                label=f"flange down (tilt < {args.tilt} rad)",
            )
            lo, hi = box.lower, box.upper
            ax.add_patch(
                Rectangle(
                    (lo[i], lo[j]),
                    hi[i] - lo[i],
                    hi[j] - lo[j],
                    fill=False,
                    ec="tab:red",
                    lw=2,
                    label="tracking box (WORKSPACES)",
                )
            )
            ax.plot(home[i], home[j], "kx", ms=9, mew=2, label="home")
            if j == 2:
                ax.axhline(0.0, color="saddlebrown", lw=1.5, label="table top")
            ax.set_xlabel("xyz"[i] + " [m]")
            ax.set_ylabel("xyz"[j] + " [m]")
            ax.set_title(f"{arm}: {name}")
            ax.set_aspect("equal")
            ax.grid(True, lw=0.3)
        frac = float(np.mean(box.contains(pos[down]))) if down.any() else 0.0
        print(
            f"{arm}: {args.samples} samples, {above.sum()} above the table, {down.sum()} "
            f"flange-down; box {box.lower.round(3).tolist()} .. {box.upper.round(3).tolist()}; "
            f"{frac:.1%} of flange-down points inside the box; home {home.round(3).tolist()}"
        )
    handles, labels = axes[-1, 0].get_legend_handles_labels()
    legend = fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=8)
    for handle in legend.legend_handles[:2]:
        handle.set_sizes([20])
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
