#!/usr/bin/env bash
# Set up a virtual environment in .venv (if needed), install the project with its
# test and dev extras (the locked versions), check that .venv holds exactly the lock,
# then run the linters and the test suite.
#   bash scripts/test.sh            # default run: lint + fast tests
#   bash scripts/test.sh -m slow    # extra pytest arguments are passed through
#   LMDS_BENCH_DEPS=latest bash scripts/test.sh   # on the newest allowed versions
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh '.[dev]'
if [ "${LMDS_BENCH_DEPS:-locked}" = locked ]; then
  .venv/bin/python scripts/check_lock.py
fi
.venv/bin/ruff check .
.venv/bin/ruff format --check .
export MUJOCO_GL=${MUJOCO_GL:-disable}  # nothing renders; no OpenGL needed
if [ "$#" -eq 0 ]; then
  set -- -m "not slow"
fi
.venv/bin/python -m pytest "$@"
