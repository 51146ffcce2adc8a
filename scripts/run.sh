#!/usr/bin/env bash
# README command 1: install dependencies, build, and run the main job on the
# embedded default, printing where the results went.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
BIN=${EVORTHO_BUILD_DIR:-build}/tools/evortho
OUT=${1:-out}
mkdir -p "$OUT"
"$BIN" build examples/caliterra -o "$OUT/caliterra_mosaic.tif" --resolution auto
echo "orthomosaic: $(realpath "$OUT/caliterra_mosaic.tif")"
