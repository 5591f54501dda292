#!/usr/bin/env bash
# Create .venv/ (Python 3.11) with the pinned requirements and install the package into it.
# Idempotent: a second run with unchanged requirements only checks a hash (well under a second).
set -euo pipefail
cd "$(dirname "$0")/.."

pick_python() {
  for candidate in "${PYTHON:-}" python3.11 python3; do
    [ -n "$candidate" ] || continue
    if command -v "$candidate" >/dev/null 2>&1 &&
       "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
      echo "$candidate"; return 0
    fi
  done
  echo "error: Python 3.11 is required (the ROS 2 Jazzy wheels are cp311 only);" \
       "install python3.11 or set PYTHON=/path/to/python3.11" >&2
  return 1
}

want=$(cat requirements.txt setup.py setup.cfg package.xml | sha256sum | cut -d' ' -f1)
stamp=.venv/.installed-sha256
if [ -x .venv/bin/python ] && [ "$(cat "$stamp" 2>/dev/null)" = "$want" ]; then
  exit 0
fi
if [ ! -x .venv/bin/python ]; then
  python=$(pick_python)
  echo "setup: creating .venv with $python" >&2
  "$python" -m venv .venv
fi
echo "setup: installing pinned requirements into .venv" >&2
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps \
  --no-build-isolation -e .
echo "$want" > "$stamp"
