#!/usr/bin/env bash
# Set up .venv (if needed), install the project, and run the default benchmark:
# the LASA handwriting benchmark (protocol lasa-rollouts-v4) on all 30 shapes.
# Extra arguments go to `lmds-bench lasa` (see `lmds-bench lasa --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e .
mkdir -p results
.venv/bin/lmds-bench lasa --json results/lasa.json "$@"
