#!/usr/bin/env bash
# README command 1: install dependencies, build, and run the main job on the
# embedded defaults: the demo (simulated day + night flights -> prepare ->
# build every type -> compare) and the real example (20 caliterra images).
# Prints where the mosaics, tables and figures went.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
BIN=${EVORTHO_BUILD_DIR:-build}/tools/evortho
OUT=${1:-out}
mkdir -p "$OUT"
"$BIN" demo -o "$OUT/demo"
"$BIN" build examples/caliterra -o "$OUT/caliterra_mosaic.tif" --resolution auto
echo "real-data orthomosaic: $(realpath "$OUT/caliterra_mosaic.tif") (report: $(realpath "$OUT/caliterra_mosaic.tif.report.md"))"
