#!/usr/bin/env bash
# One command on a fresh machine: set up, then run the shipped demo into ./out
# (a bag, describing-function reports with Bode and Nichols plots, a diagnosis and its fix).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 200) + 1 ))}
export MPLBACKEND=Agg
exec .venv/bin/stewart-emulator demo --out "${1:-out}"
