#!/usr/bin/env bash
# Configures and builds evortho (Release) into ./build. Incremental.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${EVORTHO_BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
[ -f "$BUILD_DIR/CMakeCache.txt" ] || cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release
cmake --build "$BUILD_DIR" -j "$JOBS"
