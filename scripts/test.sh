#!/usr/bin/env bash
# Set up a virtual environment in .venv (if needed), install the project with its
# test and dev extras (the locked versions), check that .venv holds exactly the lock,
# then run the linters and the test suite.
#   bash scripts/test.sh            # default run: lint + fast tests, on 2 processes
#   bash scripts/test.sh -m slow    # extra pytest arguments are passed through
#   bash scripts/test.sh -n 0 tests/lmds   # in one process (also: -p no:xdist)
#   LMDS_BENCH_DEPS=latest bash scripts/test.sh   # on the newest allowed versions
# The fast set is pyproject.toml's default (addopts -m "not slow"); an -m given here
# replaces it. The tests run on TEST_WORKERS (default 2) pytest-xdist processes unless
# the arguments say how many (-n N) or turn xdist off (-p no:xdist).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh '.[dev]'
if [ "${LMDS_BENCH_DEPS:-locked}" = locked ]; then
  .venv/bin/python scripts/check_lock.py
fi
.venv/bin/ruff check .
.venv/bin/ruff format --check .
export MUJOCO_GL=${MUJOCO_GL:-disable}  # nothing renders; no OpenGL needed
# Compile the control step's numba kernels once, here, into their on-disk cache (about
# 30 s in a fresh checkout, 2 s after): otherwise every test process compiles them again,
# and a signal a test sends meanwhile can be lost inside the compiler.
.venv/bin/python - <<'PY'
import numpy as np

from envs.tasks.env import TaskEnv
from envs.tasks.polish_v1 import _min_sqdist_2d
from envs.tasks.registry import make_task

for mode in ("position", "torque"):
    env = TaskEnv(make_task("reach-obstacle-v1", "wam", {"control_mode": mode}, 0), seed=0)
    env.reset(np.asarray(env.task.eval_starts()[0]))
    env.step(np.zeros(3))
_min_sqdist_2d(np.zeros((1, 2)), 0.0, 0.0)
PY
workers=(-n "${TEST_WORKERS:-2}" --dist worksteal)
for arg in "$@"; do
  case $arg in
    -n | -n?* | --numprocesses | --numprocesses=* | no:xdist | -pno:xdist) workers=() ;;
  esac
done
.venv/bin/python -m pytest "${workers[@]+"${workers[@]}"}" "$@"
