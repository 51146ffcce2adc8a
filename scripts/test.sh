#!/usr/bin/env bash
# README command 2: install dependencies, build, run every test through CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
BUILD_DIR=${EVORTHO_BUILD_DIR:-build}
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "${JOBS:-$(nproc)}" --timeout 900
# Fuzz the parsers briefly under ASan/UBSan (separate build-fuzz folder):
# 14 targets x EVORTHO_FUZZ_SECONDS (default 10 s here); 0 skips.
# A fixed seed: the same mutations every run (new findings come from longer
# local runs, docs/reliability.md "Fuzzing").
EVORTHO_FUZZ_SEED=${EVORTHO_FUZZ_SEED:-1} scripts/fuzz.sh "${EVORTHO_FUZZ_SECONDS:-10}"
