#!/usr/bin/env bash
# Set up mrgrid on a fresh machine and run it.
#
#   ./bootstrap.sh demo   install everything into .venv/, then run the main job on the bundled demo site
#   ./bootstrap.sh test   install everything into .venv/, then run the default test suite (what CI runs)
#
# Needs Python 3.11 (bpy 5.0.1 exists only for 3.11): set PYTHON=/path/to/python3.11 if it
# is not on PATH as python3.11. Versions are pinned by constraints.txt so a fresh machine
# resolves the same ones. Extra arguments after the verb are passed on (to pytest for
# `test`, to `mrgrid demo` for `demo`).
set -euo pipefail
cd "$(dirname "$0")"

verb="${1:-}"
case "$verb" in demo|test) shift ;; *) echo "usage: ./bootstrap.sh demo|test [args...]" >&2; exit 2 ;; esac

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

# The viewer's window test needs a virtual X display; as root on Debian/Ubuntu, install it.
if [ "$verb" = test ] && ! command -v Xvfb >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    (apt-get update -qq && apt-get install -y -qq xvfb xdotool >/dev/null) \
      || echo "bootstrap: could not install xvfb/xdotool; the window test will be skipped" >&2
  else
    echo "bootstrap: Xvfb not found (apt-get install xvfb xdotool); the window test will be skipped" >&2
  fi
fi

case "$verb" in
  demo) exec .venv/bin/mrgrid demo "$@" ;;
  test) exec .venv/bin/python -m pytest -m "not slow" "$@" ;;
esac
