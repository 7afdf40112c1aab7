#!/usr/bin/env bash
# Create .venv in the checkout (if needed) and install the project into it, editable.
#   bash scripts/setup.sh          # the project
#   bash scripts/setup.sh '.[dev]' # with the test and lint tools
# PYTHON picks the interpreter that creates the environment (default python3).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e "${1:-.}"
