#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite (lint included). Extra arguments go to pytest.
# DDS isolation is test/conftest.py's job: every session claims a free ROS_DOMAIN_ID with a lock
# file (a ROS_DOMAIN_ID set here is only a preference) and discovers on localhost only, so two
# runs started at once on one machine never see each other's traffic. The suite runs in
# LOOM_TEST_WORKERS pytest-xdist workers (default 2, one per core of the reference machine; each
# worker is a session of its own, so each claims its own domain); `-n 0` runs it in one process.
# Work stealing: the test durations range from milliseconds to a minute, and a worker that is
# done takes queued tests from the other instead of idling at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
exec .venv/bin/python -m pytest -n "${LOOM_TEST_WORKERS:-2}" --dist worksteal "$@"
