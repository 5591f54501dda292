#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite (lint included). Extra arguments go to pytest.
# DDS isolation is test/conftest.py's job: every session claims a free ROS_DOMAIN_ID with a lock
# file (a ROS_DOMAIN_ID set here is only a preference) and discovers on localhost only, so two
# runs started at once on one machine never see each other's traffic.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
exec .venv/bin/python -m pytest "$@"
