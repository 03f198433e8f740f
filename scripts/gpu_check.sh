#!/usr/bin/env bash
# The GPU numbers in one prepared run on a bare machine (see scripts/gpu_check.py and docs/gpu.md):
#
#   scripts/gpu_check.sh [--size full|tiny] [--out DIR]
#
# Installs everything into .venv/ as ./bootstrap.sh does (PyPI and the system packages), then
# prints one JSON object. On a GPU machine moderngl reaches the GPU's driver through EGL and
# the bake runs on --device auto (OptiX, else CUDA, HIP …); on a CPU machine the same run
# measures llvmpipe and Cycles on the CPU.
set -euo pipefail
cd "$(dirname "$0")/.."
./bootstrap.sh install >&2
exec .venv/bin/python scripts/gpu_check.py "$@"
