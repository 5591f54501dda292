#!/usr/bin/env bash
# Set up (if needed) and run the main job: the closed-loop demo of the paper's Scenario 1.
# Extra arguments go to `python -m loom_avoid_ros demo` (e.g. --scenario paper_scenario_2).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
# The demo's nodes talk to each other only: keep discovery on this host unless told otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
exec .venv/bin/python -m loom_avoid_ros demo --out demo_out "$@"
