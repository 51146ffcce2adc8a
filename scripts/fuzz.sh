#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz) with clang + ASan/UBSan in a
# separate build folder and runs each for a bounded time from its committed
# seed corpus; exits non-zero if any target crashes, leaks, hangs or runs out
# of memory. Usage: scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]
#   SECONDS_PER_TARGET  default $EVORTHO_FUZZ_SECONDS or 20; 0 = skip
#   TARGET              default: every target in tests/fuzz/targets.cmake
# Environment: EVORTHO_FUZZ_SEED (libFuzzer -seed; CI sets 1 so that a run
#   repeats the same mutations and a slower machine explores a prefix of
#   them; unset = random), EVORTHO_FUZZ_BUILD_DIR (build-fuzz), JOBS (nproc),
#   EVORTHO_FUZZ_WORK (build-fuzz/work: grown corpora and crash files).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-${EVORTHO_FUZZ_SECONDS:-20}}
shift || true
if [ "$SECONDS_PER_TARGET" = 0 ]; then
  echo "fuzz: skipped (0 seconds per target)"
  exit 0
fi
BUILD_DIR=${EVORTHO_FUZZ_BUILD_DIR:-build-fuzz}
JOBS=${JOBS:-$(nproc)}
WORK=${EVORTHO_FUZZ_WORK:-$BUILD_DIR/work}
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
  read -r -a TARGETS <<<"$(sed -n '/^set(EVORTHO_FUZZ_TARGETS/,/)/p' tests/fuzz/targets.cmake |
    sed 's/set(EVORTHO_FUZZ_TARGETS//; s/)//' | tr '\n' ' ')"
fi

LAUNCHER=()
command -v ccache >/dev/null && LAUNCHER=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ "${LAUNCHER[@]}" \
    -DEVORTHO_FUZZ=ON -DEVORTHO_BUILD_TESTS=OFF -DEVORTHO_BUILD_BENCH=OFF \
    -DBUILD_SHARED_LIBS=OFF >/dev/null
fi
start=$(date +%s)
cmake --build "$BUILD_DIR" -j "$JOBS" --target "${TARGETS[@]/#/fuzz_}"
echo "fuzz: built ${#TARGETS[@]} targets in $(( $(date +%s) - start )) s"

# Leak checks stay on; ASan must abort (not just report) so libFuzzer sees it.
# A failed malloc returns NULL as in production (libhdf5 checks it; in
# evortho code it becomes std::bad_alloc, which still fails the target).
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tests/fuzz/lsan.supp}
failed=()
for t in "${TARGETS[@]}"; do
  corpus="$WORK/corpus/$t"
  artifacts="$WORK/crashes/$t/"
  mkdir -p "$corpus" "$artifacts"
  seeds=(tests/fuzz/corpus/$t)
  [ -d tests/fuzz/regressions/$t ] && seeds+=(tests/fuzz/regressions/$t)
  log="$WORK/$t.log"
  # The grown corpus goes first (new inputs land there); seeds only read.
  if "$BUILD_DIR/tests/fuzz/fuzz_$t" "$corpus" "${seeds[@]}" \
      ${EVORTHO_FUZZ_SEED:+-seed="$EVORTHO_FUZZ_SEED"} \
      -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb=2048 -timeout=10 \
      -max_len=65536 -artifact_prefix="$artifacts" -print_final_stats=1 >"$log" 2>&1; then
    echo "fuzz: $t ok: $(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}') runs in ${SECONDS_PER_TARGET} s"
  else
    echo "fuzz: $t FAILED (log $log, inputs in $artifacts):"
    grep -E 'ERROR|SUMMARY|invariant|terminate|Test unit written' "$log" | head -20 || true
    failed+=("$t")
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: failures in: ${failed[*]}"
  exit 1
fi
echo "fuzz: all ${#TARGETS[@]} targets ran ${SECONDS_PER_TARGET} s each without a finding"
