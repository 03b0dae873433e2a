#!/usr/bin/env bash
# Runs the Python helpers' tests (tools/test_*.py). They need numpy only; when the system
# Python has none, a virtual environment with a pinned numpy is made under target/py-tools.
set -euo pipefail
cd "$(dirname "$0")/.."
py=python3
if ! python3 -c 'import numpy' 2>/dev/null; then
  venv=target/py-tools
  if [ ! -x "$venv/bin/python3" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy==2.2.6
  fi
  py="$venv/bin/python3"
fi
exec "$py" -m unittest discover -s tools -p 'test_*.py' "$@"
