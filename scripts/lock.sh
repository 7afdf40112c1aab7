#!/usr/bin/env bash
# Regenerate the lock envs/_lock/requirements.txt from pyproject.toml, then check that
# every locked package has a Linux x86-64 wheel for Python 3.10, 3.11 and 3.12.
#   bash scripts/lock.sh                          # keep the current pins, add what is new
#   bash scripts/lock.sh --upgrade                # newest allowed versions of everything
#   bash scripts/lock.sh --upgrade-package mujoco # move one package (repeatable)
# Extra arguments go to `uv pip compile`. uv comes from PyPI into a tools environment
# outside the checkout (TOOLS_VENV, default ~/.cache/lmds-bench/tools-venv), or set UV.
# After any change of pins: re-measure the figures of docs/results.md and the regression
# thresholds (docs/versions.md).
set -euo pipefail
cd "$(dirname "$0")/.."
LOCK=envs/_lock/requirements.txt
PY=${PYTHON:-python3}
export UV_PYTHON_DOWNLOADS=never  # resolve for the target versions; no interpreter download
UV=${UV:-}
if [ -z "$UV" ]; then
  TOOLS_VENV=${TOOLS_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/lmds-bench/tools-venv}
  if [ ! -x "$TOOLS_VENV/bin/uv" ]; then
    "$PY" -m venv "$TOOLS_VENV"
    "$TOOLS_VENV/bin/python" -m pip install -q uv
  fi
  UV=$TOOLS_VENV/bin/uv
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The current pins are passed as constraints (uv's preference for the pins already in
# the output file does not survive its Python-version forks), less those being upgraded.
upgrade_all=0
drop=()
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  case ${args[i]} in
    -U | --upgrade) upgrade_all=1 ;;
    -P | --upgrade-package) drop+=("${args[i + 1]:-}") ;;
    --upgrade-package=*) drop+=("${args[i]#*=}") ;;
  esac
done
: >"$tmp/pins.txt"
if [ -f "$LOCK" ] && [ "$upgrade_all" -eq 0 ]; then
  "$PY" scripts/check_lock.py --pins "$LOCK" "${drop[@]+"${drop[@]}"}" >"$tmp/pins.txt"
fi

# One universal file, with environment markers where Python 3.10 needs other releases.
"$UV" pip compile pyproject.toml --extra dev --extra ray --universal --python-version 3.10 -q \
  -c "$tmp/pins.txt" --custom-compile-command "bash scripts/lock.sh" -o "$LOCK" "$@"
sed -i '\|^    #   -c .*/pins\.txt$|d' "$LOCK"  # the temporary constraints file: no churn

# Wheels only, per target: fails if a package would need an sdist, and the resolution
# must give exactly the lock's pins for that Python.
for py in 3.10 3.11 3.12; do
  "$UV" pip compile pyproject.toml --extra dev --extra ray --python-version "$py" \
    --python-platform x86_64-manylinux_2_28 --only-binary :all: -c "$LOCK" \
    --no-header --no-annotate -q -o "$tmp/$py.txt"
  "$PY" scripts/check_lock.py --against "$tmp/$py.txt" --python "$py" "$LOCK"
done
