#!/usr/bin/env bash
# System packages the rendering check (scripts/render_recordings.py) needs on Debian/Ubuntu:
# Mesa's software Vulkan driver (lavapipe), so rerun's viewer can draw without a GPU.
#   sudo bash scripts/setup_render.sh
# Then: .venv/bin/python scripts/render_recordings.py --out renders/
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1
# the viewer's analytics stay off on this machine (the script also sets RERUN_ANALYTICS=0)
if [ -x .venv/bin/rerun ]; then .venv/bin/rerun analytics disable || true; fi
