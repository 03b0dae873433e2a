#!/usr/bin/env bash
# The whole test suite on a fresh machine: installs (or names) the system packages the tests
# need (tools/setup.sh), runs `cargo test`, then the Python helpers' tests (tools/test_*.py, with pytest; numpy only: when the system Python
# has none, a virtual environment with pinned numpy and pytest is made under target/py-tools),
# then validates the glTF files that `cargo test` exported with the Khronos glTF Validator (npm,
# pinned).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
# Mesa wants a private runtime folder; without one it only warns.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/hoipage-xdg-$(id -u)}"
mkdir -p -m 700 "$XDG_RUNTIME_DIR"
cargo test --workspace --locked
py=python3
if ! python3 -c 'import numpy' 2>/dev/null; then
  venv=target/py-tools
  if [ ! -x "$venv/bin/python3" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy==2.2.6 pytest==8.3.5
  fi
  py="$venv/bin/python3"
fi
# The importer's test also loads, aligns and optimises its bundle with the hoipage that
# `cargo test` built.
if [ -x target/debug/hoipage ]; then
  export HOIPAGE_BIN="$PWD/target/debug/hoipage"
fi
if "$py" -c 'import pytest' 2>/dev/null; then
  "$py" -m pytest -q tools "$@"
else
  "$py" -m unittest discover -s tools -p 'test_*.py' "$@"
fi

# glTF files exported by `cargo test` (tests/export.rs) through the Khronos glTF Validator.
shopt -s nullglob
glbs=(target/test-exports/*.glb)
if [ ${#glbs[@]} -eq 0 ]; then
  echo "tools/test.sh: no exported glTF files; run cargo test first" >&2
  exit 1
fi
if [ ! -d target/npm/node_modules/gltf-validator ]; then
  npm install --silent --no-audit --no-fund --prefix target/npm gltf-validator@2.0.0-dev.3.10 >/dev/null
fi
NODE_PATH=target/npm/node_modules node tools/validate_gltf.cjs "${glbs[@]}"
