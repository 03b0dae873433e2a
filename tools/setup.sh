#!/usr/bin/env bash
# Installs the system packages the tests need, when they are missing: numpy, pytest and venv
# for the Python helpers' tests; lavapipe (software Vulkan) and Xvfb for the viewer's tests;
# Node.js for the Khronos glTF Validator; Blender for the export's real-client test; Slurm and
# munge for the batch's cluster test. As root with apt-get it installs them; otherwise it names
# what to install and fails (for Blender and Slurm it only warns: tests/blender.rs and
# tests/slurm.rs then skip loudly, except under CI).
set -euo pipefail

pkgs=(python3-numpy python3-pytest python3-venv mesa-vulkan-drivers libvulkan1 libegl1
  libegl-mesa0 libgl1-mesa-dri libxkbcommon-x11-0 libx11-xcb1 libxcursor1 libxrandr2 libxi6
  xvfb xauth)
command -v npm >/dev/null || pkgs+=(nodejs npm)
# Debian 12's Blender 3.4 (about 170 packages, under a minute); its glTF importer needs the
# system numpy above. Slurm and munge for the batch's real-cluster test (a one-node cluster the
# test starts itself; about 10 s to install).
optional=()
command -v blender >/dev/null || optional+=(blender)
command -v slurmctld >/dev/null || optional+=(slurm-wlm)
command -v munged >/dev/null || optional+=(munge)

missing=()
if command -v dpkg-query >/dev/null; then
  for p in "${pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
else
  # Not Debian: check the commands the tests run.
  for c in xvfb-run python3 node npm; do
    command -v "$c" >/dev/null || missing+=("$c")
  done
fi
[ ${#missing[@]} -eq 0 ] && [ ${#optional[@]} -eq 0 ] && exit 0

if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "tools/setup.sh: installing ${missing[*]} ${optional[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq --no-install-recommends "${missing[@]}" "${optional[@]}" >/dev/null
elif [ ${#missing[@]} -eq 0 ]; then
  echo "tools/setup.sh: WARNING: ${optional[*]} not installed; tests/blender.rs (Blender) and" >&2
  echo "  tests/slurm.rs (Slurm, munge) skip without them. Install: sudo apt-get install ${optional[*]}" >&2
else
  echo "tools/setup.sh: the tests need these system packages: ${missing[*]}" >&2
  echo "  install them with: sudo apt-get install ${missing[*]}" >&2
  exit 1
fi
