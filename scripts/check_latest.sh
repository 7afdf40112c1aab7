#!/usr/bin/env bash
# Keep pyproject.toml's ranges true: in a fresh virtual environment, install the newest
# versions the ranges allow (not the lock), print what was installed and how it differs
# from the lock, and run the fast tests of the library plus a few of the benchmark
# suite's (MuJoCo, mink, pinocchio, rerun). Exit non-zero when a test fails.
#   bash scripts/check_latest.sh             # pytest arguments replace the default set
# Called by .ci/run after the slow tests. Takes a few minutes (install + tests).
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
VENV="$tmp/venv" LMDS_BENCH_DEPS=latest bash scripts/setup.sh '.[dev]'
echo "check_latest: installed (newest allowed by pyproject.toml):"
"$tmp/venv/bin/python" -m pip freeze --exclude-editable | sed 's/^/  /'
"$tmp/venv/bin/python" - <<'EOF'
from envs.provenance import drift_warning, version_drift

drift = version_drift()
print(f"check_latest: {len(drift)} package(s) differ from the lock" + (":" if drift else ""))
for line in drift:
    print(f"  {line}")
print(drift_warning() or "check_latest: the newest allowed versions are the lock's")
EOF
if [ "$#" -eq 0 ]; then
  set -- tests/lmds tests/envs/test_provenance.py tests/envs/robot/test_controller.py \
    tests/envs/outputs/test_rerun.py -m "not slow" -q -p no:cacheprovider
fi
export MUJOCO_GL=${MUJOCO_GL:-disable}
"$tmp/venv/bin/python" -m pytest "$@"
