#!/usr/bin/env bash
# Soak under AddressSanitizer + LeakSanitizer + UBSan (issue 18, item 6):
# builds every library, tests/e2e/soak_test and bench/soak_bench with gcc
# -fsanitize=address,undefined in a separate folder, runs the soak test cases
# (repeated builds, two concurrent builds with their own contexts, one of
# them cancelled) and then RUNS builds of the synthetic survey in one
# process; LeakSanitizer checks for leaks at exit. Exits non-zero on any
# sanitizer report, unequal build or failed test.
#   scripts/sanitize_soak.sh [RUNS]    default 50
# Environment: EVORTHO_ASAN_BUILD_DIR (build-asan), JOBS (nproc),
#   EVORTHO_SOAK_RSS_TOLERANCE (soak_bench --rss-tolerance, default 0.3).
# gcc, not clang: the Debian libraries (Ceres, OpenCV, GDAL) and OpenMP
# (libgomp) come from gcc; none of them is instrumented, only evortho is.
# -O1 -g1: line numbers in the reports, a cheaper compile than -O2 -g.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-50}
BUILD_DIR=${EVORTHO_ASAN_BUILD_DIR:-build-asan}
JOBS=${JOBS:-$(nproc)}
TOLERANCE=${EVORTHO_SOAK_RSS_TOLERANCE:-0.3}  # ASan shadow + quarantine: RSS +19 % in 50 builds

# Leaks are reported at exit (also at the test listing the build runs); the
# suppressions name only leaks inside the uninstrumented libraries.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=0:detect_stack_use_after_return=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tests/e2e/lsan.supp:print_suppressions=1}

LAUNCHER=()
command -v ccache >/dev/null && LAUNCHER=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
SAN="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=gcc -DCMAKE_CXX_COMPILER=g++ "${LAUNCHER[@]}" \
    -DCMAKE_C_FLAGS="$SAN" -DCMAKE_CXX_FLAGS="$SAN" \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
fi
start=$(date +%s)
cmake --build "$BUILD_DIR" -j "$JOBS" --target soak_test soak_bench
echo "sanitize_soak: built in $(( $(date +%s) - start )) s"

log_dir="$BUILD_DIR/sanitize_soak"
mkdir -p "$log_dir"

start=$(date +%s)
if ! "$BUILD_DIR/tests/e2e/soak_test" >"$log_dir/soak_test.log" 2>&1; then
  echo "sanitize_soak: soak_test FAILED (log $log_dir/soak_test.log):"
  grep -E 'ERROR|SUMMARY|FAILED|runtime error' "$log_dir/soak_test.log" | head -20 || true
  exit 1
fi
echo "sanitize_soak: soak_test passed in $(( $(date +%s) - start )) s: $(grep -E '^\[  PASSED' "$log_dir/soak_test.log")"

start=$(date +%s)
if ! "$BUILD_DIR/bench/soak_bench" --runs "$RUNS" --frames-per-strip 4 --width 320 --quiet \
    --rss-tolerance "$TOLERANCE" >"$log_dir/soak_bench.csv" 2>"$log_dir/soak_bench.log"; then
  echo "sanitize_soak: soak_bench FAILED (logs $log_dir/soak_bench.{csv,log}):"
  tail -n 2 "$log_dir/soak_bench.csv" || true
  grep -E 'ERROR|SUMMARY|runtime error' "$log_dir/soak_bench.log" | head -20 || true
  exit 1
fi
echo "sanitize_soak: soak_bench $RUNS builds in $(( $(date +%s) - start )) s, no sanitizer report:"
tail -n 1 "$log_dir/soak_bench.csv"
