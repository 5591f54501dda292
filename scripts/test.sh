#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite (lint included). Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
# Every run gets its own DDS domain on localhost only, unless the caller chose one.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 101) + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset RMW_IMPLEMENTATION
exec .venv/bin/python -m pytest "$@"
