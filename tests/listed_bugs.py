"""Put each kind of bug of the mutation-testing issue into a copy of the code, one at a
time, and check that a fast test fails (docs/testing.md).

Usage: .venv/bin/python tests/listed_bugs.py [NAME ...]
Each bug is a text replacement in one file of a temporary copy of the checkout; the copy
is imported first (PYTHONPATH) and the given fast test files run with ``-x``. Prints one
line per bug (caught or MISSED) and exits non-zero if any bug is missed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parent.parent

GP = ["tests/lmds/test_gpmds_boundaries.py"]
RO = ["tests/lmds/test_rollout_metrics_boundaries.py"]
CRIT = ["tests/envs/tasks/test_criteria.py"]
TEACH = ["tests/envs/teaching/test_teacher_boundaries.py"]


class Bug(NamedTuple):
    name: str
    path: str
    old: str
    new: str
    tests: list[str]


BUGS = [
    Bug(
        "batch path drops the identity blend",
        "lmds/gpmds.py",
        "        out *= self._shape.blend_batch(X)[:, None]\n",
        "",
        GP,
    ),
    Bug(
        "kernel support 0.1% past locality_radius",
        "lmds/_gp.py",
        "self.inv_c = 1.0 / self.c",
        "self.inv_c = 1.0 / (self.c * 1.001)",
        GP,
    ),
    Bug(
        "locality_radius reported 0.1% off",
        "lmds/_gp.py",
        "self.c = self.lengthscale * math.sqrt(self.m * (self.m + 1))",
        "self.c = self.lengthscale * math.sqrt(self.m * (self.m + 1)) * 1.001",
        GP,
    ),
    Bug(
        "max_speed ignored (single point)",
        "lmds/gpmds.py",
        "        if self._max_speed is None:\n            return v\n",
        "        return v\n",
        GP,
    ),
    Bug(
        "max_speed ignored (batch)",
        "lmds/gpmds.py",
        "        if self._max_speed is not None:\n            nv = np.linalg.norm(V, axis=1)",
        "        if False:\n            nv = np.linalg.norm(V, axis=1)",
        GP,
    ),
    Bug(
        "kappa_max clip ignored",
        "lmds/_modulation.py",
        "np.clip(nv[idx] / nf[idx] - 1.0, self.floor, self.kmax)",
        "np.maximum(nv[idx] / nf[idx] - 1.0, self.floor)",
        GP,
    ),
    Bug(
        "set_hyperparameters refactorises only on a lengthscale change",
        "lmds/gpmds.py",
        "if (gp.lengthscale, gp.sf2, gp.sn2) != old and gp.n:",
        "if gp.lengthscale != old[0] and gp.n:",
        GP,
    ),
    Bug(
        "model saved with float32 internals",
        "lmds/_gpmds_io.py",
        "        alpha=gp.alpha,\n",
        "        alpha=gp.alpha.astype(np.float32),\n",
        GP,
    ),
    Bug(
        "2-D target angle -pi not mapped to +pi (gpmds)",
        "lmds/_modulation.py",
        "            phi[phi == -math.pi] = math.pi\n",
        "",
        GP,
    ),
    Bug(
        "2-D angle -pi not mapped to +pi (minimal_rotation)",
        "lmds/rotations.py",
        "        if phi == -math.pi:\n            phi = math.pi\n",
        "",
        RO,
    ),
    Bug(
        "solve_ivp failure not reported",
        "lmds/rollout.py",
        "if sol.status == -1 or not finite.all():",
        "if not finite.all():",
        RO,
    ),
    Bug(
        "early-success radius halved",
        "lmds/rollout.py",
        "if np.linalg.norm(x0 - att) <= target_radius:",
        "if np.linalg.norm(x0 - att) <= target_radius / 2:",
        RO,
    ),
    Bug(
        "mean_reference_distance ignores its sample count",
        "lmds/metrics.py",
        "pts = resample_by_arc_length(path, n)",
        "pts = resample_by_arc_length(path)",
        RO,
    ),
    Bug(
        "swept_error_area without the absolute value",
        "lmds/metrics.py",
        "area = 0.5 * np.abs(np.sum(",
        "area = 0.5 * (np.sum(",
        RO,
    ),
    Bug(
        "teacher noise 10x",
        "envs/teaching/teacher.py",
        "self.rng.normal(0.0, self.noise, 3)",
        "self.rng.normal(0.0, 10 * self.noise, 3)",
        TEACH,
    ),
    Bug(
        "late teacher's contact margin multiplied",
        "envs/teaching/teacher.py",
        "t.contact_margin / (t.late_factor",
        "t.contact_margin * (t.late_factor",
        TEACH,
    ),
    Bug(
        "never releasing at the end of an open path",
        "envs/teaching/teacher.py",
        "            if over or at_end:",
        "            if over:",
        TEACH,
    ),
    Bug(
        "recording a velocity other than the commanded one",
        "envs/teaching/teacher.py",
        "self._V.append(np.array(v, dtype=float))",
        "self._V.append(np.array(v_policy, dtype=float))",
        TEACH,
    ),
    Bug(
        "reach tolerance doubled (tracker)",
        "envs/tasks/reach_obstacle_v1.py",
        "if self.final_distance < self.tolerance:",
        "if self.final_distance < 2 * self.tolerance:",
        CRIT,
    ),
    Bug(
        "reach tolerance doubled (config)",
        "envs/tasks/reach_obstacle_v1.py",
        "success_tolerance: float = 0.01",
        "success_tolerance: float = 0.02",
        CRIT,
    ),
    Bug(
        "polish height tolerance x1.5",
        "envs/tasks/polish_v1.py",
        "self._herr <= c.height_tolerance",
        "self._herr <= 1.5 * c.height_tolerance",
        CRIT,
    ),
    Bug(
        "polish period-spread tolerance x2",
        "envs/tasks/polish_v1.py",
        "/ periods.mean() <= c.period_tolerance:",
        "/ periods.mean() <= 2 * c.period_tolerance:",
        CRIT,
    ),
    Bug(
        "polish cycle progress ignores the direction",
        "envs/tasks/polish_v1.py",
        "self._progress += _wrap(phase - self._phase) * c.pattern_direction",
        "self._progress += abs(_wrap(phase - self._phase))",
        CRIT,
    ),
    Bug(
        "lasa-arm path tolerance x10",
        "envs/tasks/lasa_arm_v1.py",
        "self.mrd <= self.task.config.path_tolerance",
        "self.mrd <= 10 * self.task.config.path_tolerance",
        CRIT,
    ),
    Bug(
        "lasa-arm convergence tolerance x3",
        "envs/tasks/lasa_arm_v1.py",
        "if self.final_distance < self.task.config.success_tolerance:",
        "if self.final_distance < 3 * self.task.config.success_tolerance:",
        CRIT,
    ),
    Bug(
        "contact seen in one geom order only",
        "envs/tasks/env.py",
        "hit = (is_arm[a] & is_obs[b]) | (is_obs[a] & is_arm[b])",
        "hit = is_arm[a] & is_obs[b]",
        CRIT,
    ),
    Bug(
        "stall detection disabled",
        "envs/tasks/env.py",
        "if slow >= config.stall_time and may_stall():",
        "if False and slow >= config.stall_time and may_stall():",
        CRIT,
    ),
    Bug(
        "start-vs-obstacle margin 10x smaller",
        "envs/tasks/base.py",
        "FLANGE_RADIUS = 0.05\n",
        "FLANGE_RADIUS = 0.005\n",
        CRIT,
    ),
    Bug(
        "episode time limit doubled (rule)",
        "envs/tasks/env.py",
        "if t >= config.time_limit - 1e-9:",
        "if t >= 2 * config.time_limit - 1e-9:",
        CRIT,
    ),
    Bug(
        "episode time limit doubled (config)",
        "envs/tasks/reach_obstacle_v1.py",
        "time_limit: float = 8.0",
        "time_limit: float = 16.0",
        CRIT,
    ),
]


def check(bug: Bug) -> bool:
    """True if a test fails with ``bug`` in the code."""
    with tempfile.TemporaryDirectory(prefix="lmds-bug-") as tmp:
        for name in ("lmds", "envs", "tests", "assets"):
            shutil.copytree(
                ROOT / name, Path(tmp) / name, ignore=shutil.ignore_patterns("__pycache__")
            )
        shutil.copy(ROOT / "pyproject.toml", tmp)
        target = Path(tmp) / bug.path
        text = target.read_text()
        if text.count(bug.old) != 1:
            raise SystemExit(f"{bug.name}: the text to replace is not once in {bug.path}")
        target.write_text(text.replace(bug.old, bug.new))
        env = {**os.environ, "PYTHONPATH": tmp, "MUJOCO_GL": "disable"}
        env["HYPOTHESIS_PROFILE"] = "mutation"
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider"]
        cmd += ["-m", "not slow", *bug.tests]
        res = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True)
        return res.returncode == 1


def main(names: list[str]) -> int:
    missed = 0
    for bug in BUGS:
        if names and not any(n in bug.name for n in names):
            continue
        caught = check(bug)
        missed += not caught
        print(f"{'caught' if caught else 'MISSED'}  {bug.name}", flush=True)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
