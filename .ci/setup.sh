#!/usr/bin/env bash
# Set up lenssim on a fresh machine: the fast-path system library (libLLVM >= 17 for
# Dr.Jit's CPU JIT), a virtual environment in .venv, lenssim and its dependencies.
#   bash .ci/setup.sh          # runtime dependencies
#   bash .ci/setup.sh --test   # plus the test extras (OpenCV, SciPy, emva1288, Dask)
set -euo pipefail
cd "$(dirname "$0")/.."

extras=""
if [[ "${1:-}" == "--test" ]]; then extras="[test]"; fi

have_llvm() {
    local f
    for f in /usr/lib/*/libLLVM.so.1[7-9]* /usr/lib/*/libLLVM-1[7-9].so* /usr/lib/*/libLLVM.so.[2-9][0-9]* \
             /usr/lib/*/libLLVM-[2-9][0-9].so* /usr/lib/llvm-1[7-9]/lib/libLLVM*.so* /usr/lib/llvm-[2-9][0-9]/lib/libLLVM*.so*; do
        [[ -e "$f" ]] && return 0
    done
    return 1
}

if ! have_llvm; then
    if command -v apt-get >/dev/null 2>&1 && [[ $(id -u) -eq 0 ]]; then
        echo "setup: installing libllvm19 (Dr.Jit's LLVM backend crashes with libLLVM 15)"
        apt-get update -qq >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
    elif command -v apt-get >/dev/null 2>&1 && command -v sudo >/dev/null 2>&1; then
        sudo apt-get update -qq >/dev/null && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
    else
        echo "setup: no libLLVM >= 17 found and cannot install one; lenssim will use the slow scalar" \
             "variant (install LLVM >= 17 or set DRJIT_LIBLLVM_PATH)" >&2
    fi
fi

PY=${PYTHON:-python3}
if [[ ! -x .venv/bin/python ]]; then
    "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e ".${extras}"
if [[ -n "$extras" ]]; then
    # the lens-design reference of the lens-system tests, without the Qt GUI its metadata pulls
    .venv/bin/python -m pip install -q --no-deps "opticalglass==1.1.1" "rayoptics==0.9.8"
fi
.venv/bin/lenssim doctor
