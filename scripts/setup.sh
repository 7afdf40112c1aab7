#!/usr/bin/env bash
# Create .venv in the checkout (if needed) and install the project into it, editable.
#   bash scripts/setup.sh            # the locked versions (envs/_lock/requirements.txt)
#   bash scripts/setup.sh '.[dev]'   # the same (the lock includes the test and lint tools)
#   bash scripts/setup.sh --latest   # the newest versions pyproject.toml allows instead
#   LMDS_BENCH_DEPS=latest bash scripts/setup.sh '.[dev]'   # the same switch
# The lock is what the figures of docs/results.md and the regression thresholds were measured
# with (docs/versions.md); with the lock, packages it does not list are removed from
# an existing .venv, so the environment is exactly the lock.
# PYTHON picks the interpreter that creates the environment (default python3);
# VENV the environment's folder (default .venv in the checkout).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
VENV=${VENV:-.venv}
DEPS=${LMDS_BENCH_DEPS:-locked}
target=.
for arg in "$@"; do
  case $arg in
    --latest) DEPS=latest ;;
    --locked) DEPS=locked ;;
    -*) echo "setup.sh: unknown option $arg (valid: --latest, --locked)" >&2; exit 2 ;;
    *) target=$arg ;;
  esac
done
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
pip=("$VENV/bin/python" -m pip)
"${pip[@]}" install -q --upgrade pip
case $DEPS in
  locked)
    "${pip[@]}" install -q -r envs/_lock/requirements.txt
    "${pip[@]}" install -q --no-deps -e "$target"
    mapfile -t extra < <("$VENV/bin/python" scripts/check_lock.py --extras)
    if [ "${#extra[@]}" -gt 0 ]; then
      echo "setup.sh: removing packages the lock does not list: ${extra[*]}"
      "${pip[@]}" uninstall -q -y "${extra[@]}"
    fi
    ;;
  latest)
    # Newest versions of the dependencies (and extras) that pyproject.toml allows.
    "${pip[@]}" install -q --upgrade --upgrade-strategy eager -e "$target"
    ;;
  *)
    echo "setup.sh: LMDS_BENCH_DEPS must be 'locked' or 'latest', got '$DEPS'" >&2
    exit 2
    ;;
esac
