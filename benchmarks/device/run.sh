#!/usr/bin/env bash
# lenssim's CUDA check (issue 15): the whole test suite on the CUDA variant, then the benchmarks,
# in one prepared run on a GPU machine.
#
# Here first, once (needs the package registry):   .venv/bin/python benchmarks/device/pack.py
# Then on the GPU machine, from the repository root, carrying .device/ (the device tool's run
# with carry [".device"]):
#
#     bash benchmarks/device/run.sh [all|tests|bench] [--quick]
#
# all (default) runs both; tests or bench one of them (when one call's time limit cannot hold
# both, two calls on the warm machine: the installed packages stay in /tmp between them).
# --quick: a few test files and one short benchmark (a rehearsal of the script, e.g. on LLVM).
# Logs go to $OUT (the device tool brings them back), else to /tmp/lenssim-device:
#   device.txt (GPU, lenssim doctor), tests.txt, bench.txt, summary.txt.
# Mitsuba's "auto" variant is CUDA where a GPU works (lenssim.engine), so the suite and every
# scene-driven benchmark run on cuda_ad_rgb there without a flag; device.txt says which ran.
# LENSSIM_DEVICE_TESTS picks test files or ids instead of tests/; LENSSIM_DEVICE_PYTEST replaces
# the default pytest arguments ("-n 4 --dist loadfile" where pytest-xdist is installed; "" for one
# process); LENSSIM_DEVICE_BACKEND sets bench_warp's backend (default cuda, or llvm where no GPU
# is seen); LENSSIM_DEVICE_PYTHON the interpreter (default python3).
set -uo pipefail
cd "$(dirname "$0")/../.."

what=all
quick=0
for arg in "$@"; do
    case "$arg" in
        all|tests|bench) what=$arg ;;
        --quick) quick=1 ;;
        *) echo "run.sh: unknown argument '$arg' (all, tests, bench, --quick)" >&2; exit 2 ;;
    esac
done
out=${OUT:-/tmp/lenssim-device}
mkdir -p "$out"
py=${LENSSIM_DEVICE_PYTHON:-python3}

# the packages: into a site folder of /tmp, once per machine
site=/tmp/lenssim-site
if [ -d .device ] && [ ! -e "$site/.installed" ]; then
    "$py" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target "$site" \
        .device/wheels/*.whl || { echo "run.sh: installing .device/wheels failed" >&2; exit 1; }
    "$py" -c "import sys, tarfile; tarfile.open(sys.argv[1]).extractall(sys.argv[2], filter='data')" \
        .device/mitsuba.tar.xz "$site" || { echo "run.sh: unpacking mitsuba failed" >&2; exit 1; }
    touch "$site/.installed"
fi
# the packages and this checkout on the interpreter's path: a .pth file in its site-packages where
# it may be written (the security tests run lenssim in fresh processes without PYTHONPATH), and
# PYTHONPATH for the rest
paths="$PWD"
[ -d "$site" ] && paths="$site:$PWD"
site_packages=$("$py" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
if [ -w "$site_packages" ]; then
    tr ':' '\n' <<< "$paths" > "$site_packages/lenssim-device.pth"
fi
export PYTHONPATH="$paths${PYTHONPATH:+:$PYTHONPATH}"
export PYTHONUNBUFFERED=1
# Dr.Jit opens libcuda.so / libnvoptix.so.1 through the loader's path and /usr/lib/<arch>; a driver
# mounted elsewhere (/usr/local/nvidia here) is named to it explicitly
for lib in /usr/local/nvidia/lib64 /usr/local/nvidia/lib /usr/lib64; do
    [ -z "${DRJIT_LIBCUDA_PATH:-}" ] && [ -e "$lib/libcuda.so.1" ] && export DRJIT_LIBCUDA_PATH="$lib/libcuda.so.1"
    [ -z "${DRJIT_LIBOPTIX_PATH:-}" ] && [ -e "$lib/libnvoptix.so.1" ] && export DRJIT_LIBOPTIX_PATH="$lib/libnvoptix.so.1"
done

{
    date -u
    command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
    echo "DRJIT_LIBCUDA_PATH=${DRJIT_LIBCUDA_PATH:-} DRJIT_LIBOPTIX_PATH=${DRJIT_LIBOPTIX_PATH:-}"
    ldconfig -p 2>/dev/null | grep -E "libcuda\.so|libnvoptix|libLLVM" || true
    "$py" -m lenssim doctor --render-check
} > "$out/device.txt" 2>&1
cat "$out/device.txt"
if grep -q "cuda_ad_" "$out/device.txt"; then backend=${LENSSIM_DEVICE_BACKEND:-cuda}; else backend=${LENSSIM_DEVICE_BACKEND:-llvm}; fi

status=0
if [ "$what" != bench ]; then
    # shellcheck disable=SC2206
    tests=(${LENSSIM_DEVICE_TESTS:-tests})  # a rerun of some: LENSSIM_DEVICE_TESTS="tests/a.py tests/b.py::test_c"
    [ "$quick" = 1 ] && tests=(tests/core/test_png.py tests/core/test_truth.py tests/batch/test_batch_run.py)
    timeout=()
    "$py" -c "import pytest_timeout" 2>/dev/null && timeout=(--timeout 300)
    # four test processes where pytest-xdist is installed (a test file stays in one process: its
    # module fixtures are shared), each with a quarter of the cores for Dr.Jit's LLVM threads
    parallel=""
    if "$py" -c "import xdist" 2>/dev/null; then
        parallel="-n 4 --dist loadfile"
        export DRJIT_NUM_THREADS=${DRJIT_NUM_THREADS:-$(( ($(nproc) + 3) / 4 ))}
    fi
    # shellcheck disable=SC2086
    "$py" -m pytest -q -p no:cacheprovider -rfE "${timeout[@]}" ${LENSSIM_DEVICE_PYTEST-$parallel} "${tests[@]}" \
        2>&1 | tee "$out/tests.txt"
    status=${PIPESTATUS[0]}
fi

if [ "$what" != tests ]; then
    : > "$out/bench.txt"
    bench() {  # one benchmark, its command line first, each bounded so the rest still run
        local limit=$1; shift
        echo "\$ $*" | tee -a "$out/bench.txt"
        timeout "$limit" "$py" "$@" 2>&1 | tee -a "$out/bench.txt"
        echo | tee -a "$out/bench.txt"
    }
    if [ "$quick" = 1 ]; then
        bench 120 benchmarks/bench_warp.py --sizes 640x480 --repeat 1 --lenses "1 map" --backend "$backend"
    else
        bench 90 benchmarks/bench_render.py --repeat 3
        bench 90 benchmarks/bench_warp.py --sizes 1920x1080,4096x3072 --repeat 3 --backend "$backend"
        bench 60 benchmarks/bench_sensor.py --repeat 2
        bench 60 benchmarks/bench_frame.py --repeat 2
        bench 60 benchmarks/bench_frame.py --scene scenes/dof_row.toml --repeat 2
        bench 90 benchmarks/bench_batch.py --spp 4 16 --outputs default --processes 2
        bench 60 benchmarks/bench_memory.py --repeat 1
        bench 60 benchmarks/bench_motion.py --repeat 3
        bench 60 benchmarks/bench_diffraction.py --repeat 1
    fi
fi

{
    echo "lenssim device run: $what$([ "$quick" = 1 ] && echo ' (quick)'), $(date -u)"
    grep -m1 -E "variant|engine" "$out/device.txt"
    [ -f "$out/tests.txt" ] && tail -n 1 "$out/tests.txt"
    [ -f "$out/bench.txt" ] && grep -E "^\\$ |asked|×" "$out/bench.txt" | head -60
} > "$out/summary.txt"
cat "$out/summary.txt"
exit "$status"
