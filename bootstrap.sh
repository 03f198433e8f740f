#!/usr/bin/env bash
# Set up mrgrid on a fresh machine and run it.
#
#   ./bootstrap.sh demo   install everything into .venv/, then run the main job on the bundled demo site
#   ./bootstrap.sh test   install everything into .venv/, then run the default test suite (what CI runs)
#   ./bootstrap.sh install  install everything into .venv/ and stop (scripts/gpu_check.sh uses it)
#
# Needs Python 3.11 (bpy 5.0.1 exists only for 3.11): set PYTHON=/path/to/python3.11 if it
# is not on PATH as python3.11. Versions are pinned by constraints.txt so a fresh machine
# resolves the same ones. Extra arguments after the verb are passed on (to pytest for
# `test`, to `mrgrid demo` for `demo`).
set -euo pipefail
cd "$(dirname "$0")"

verb="${1:-}"
case "$verb" in demo|test|install) shift ;; *) echo "usage: ./bootstrap.sh demo|test|install [args...]" >&2; exit 2 ;; esac

PY="${PYTHON:-python3.11}"
if ! command -v "$PY" >/dev/null 2>&1; then
  echo "bootstrap: $PY not found; mrgrid needs Python 3.11 (set PYTHON=...)" >&2
  exit 1
fi
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade "pip>=24"
.venv/bin/python -m pip install --quiet -c constraints.txt -e ".[all]"

# System libraries: EGL + Mesa (llvmpipe) for the offline VDTM and the viewer, the X client
# libraries the bpy module loads, Xvfb + xdotool for the viewer's window test, and Chromium
# for the web viewer (its tests and `mrgrid bench web`; WebGL2 through SwiftShader). On a
# bare Debian/Ubuntu (as root) the missing ones are installed; elsewhere this says what to
# install, and the tests that need them fail rather than skip.
SYSTEM_PACKAGES="libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libglx-mesa0 libx11-6 libxext6 libxrender1
  libxxf86vm1 libxfixes3 libxi6 libxkbcommon0 libsm6 libice6 xvfb xdotool chromium"
missing=""
if command -v dpkg-query >/dev/null 2>&1; then
  for pkg in $SYSTEM_PACKAGES; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing="$missing $pkg"
  done
fi
if [ -n "$missing" ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "bootstrap: installing system packages:$missing" >&2
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null) \
      || { echo "bootstrap: could not install:$missing" >&2; exit 1; }
  else
    echo "bootstrap: missing system packages:$missing" >&2
    echo "bootstrap: install them (Debian/Ubuntu: sudo apt-get install$missing; elsewhere: EGL with Mesa," >&2
    echo "bootstrap: the X11 client libraries, Xvfb and xdotool), then run this again" >&2
    [ "$verb" != demo ] && exit 1
  fi
elif ! command -v dpkg-query >/dev/null 2>&1; then
  echo "bootstrap: not Debian/Ubuntu: make sure EGL with Mesa, the X11 client libraries, Xvfb and xdotool are installed" >&2
fi

# The web viewer's bundle (online_viewer/web/dist): npm ci + esbuild, pinned by
# package-lock.json; rebuilt only when a source is newer than the bundle.
if command -v npm >/dev/null 2>&1; then
  .venv/bin/python -c "from online_viewer.web_assets import build_web; build_web()" \
    || { echo "bootstrap: building the web viewer failed" >&2; exit 1; }
else
  echo "bootstrap: node and npm not found: the web viewer (mrgrid serve, its tests) needs them to build" >&2
  [ "$verb" != demo ] && exit 1
fi

case "$verb" in
  install) exit 0 ;;
  demo) exec .venv/bin/mrgrid demo "$@" ;;
  test) exec .venv/bin/python -m pytest "$@" ;;  # the default suite: pyproject.toml deselects slow tests
esac
