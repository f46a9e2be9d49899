#!/usr/bin/env bash
# Creates ./.venv (if missing) and installs stewart_emulator with its PyPI dependencies
# (real ROS 2 Jazzy rclpy with Fast DDS, message packages, numpy, scipy, mcap, rosbags, ...),
# at the exact versions of constraints.txt (docs/DEVELOPING.md, "Pinned versions").
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip >/dev/null 2>&1 || true
.venv/bin/python -m pip install --quiet -c constraints.txt '.[test,flight]' 2>&1 \
  | grep -v -E "is ignored|neither a file" || true
.venv/bin/python -c "import rclpy, stewart_emulator" || { echo "install failed" >&2; exit 1; }
