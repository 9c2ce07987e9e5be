#!/usr/bin/env bash
# Install the optional real-VISTA extra: the system libraries for headless OpenGL (Mesa EGL, software
# rendering, no GPU or display needed) and the pinned pip packages of environment-vista.lock.
# Idempotent: present packages are skipped. Usage: scripts/install_vista.sh [VENV]   (default: .venv)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${1:-${VENV:-.venv}}"
PY="$VENV/bin/python"
[ -x "$PY" ] || { echo "install_vista: no Python at $PY; build the environment first (make test or make reproduce)" >&2; exit 1; }

# EGL loader + Mesa's EGL vendor + libGL (PyOpenGL resolves GL entry points through it) + Mesa's llvmpipe driver.
SYS_PKGS=(libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri)
if command -v dpkg-query >/dev/null 2>&1; then
  missing=()
  for p in "${SYS_PKGS[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ "${#missing[@]}" -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    echo "install_vista: apt-get install ${missing[*]}"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
else
  echo "install_vista: not a Debian/Ubuntu system; make sure Mesa EGL (libEGL, libGL, llvmpipe) is installed" >&2
fi

# The extra's packages, with the base lock as constraints so nothing already pinned moves.
"$PY" -m pip install --quiet -c environment.lock -r environment-vista.lock
PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}" "$PY" -c \
  "from avlib.envs.vista_real.compat import render_check; print('install_vista: ok, VISTA 2.0.6 renders with', render_check())"
