#!/usr/bin/env bash
# Event frames against the truth on the held-out flights (issue 19 item 2):
# `evortho prepare` with each reconstruction method (no fusion), then
# build/bench/eval_frames per method (per-frame affine fit, PSNR/SSIM over the
# RGB-covered pixels; pipeline/frame_quality.h). Prints a Markdown table.
#   scripts/eval_recon_frames.sh DATA/heldout OUT [methods...]
set -euo pipefail
HELD=${1:?usage: eval_recon_frames.sh HELDOUT_DIR OUT [methods]}
OUT=${2:?usage: eval_recon_frames.sh HELDOUT_DIR OUT [methods]}
shift 2
METHODS=${*:-hpf hpf2 cf learned}
BUILD=${EVORTHO_BUILD_DIR:-$(dirname "$0")/../build}
mkdir -p "$OUT"
echo "| sequence | method | PSNR (dB) | SSIM | frames |"
echo "|---|---|---|---|---|"
for seq in "$HELD"/*/; do
  name=$(basename "$seq")
  [ -f "$seq/truth/meta.json" ] || continue
  args=()
  for m in $METHODS; do
    prep="$OUT/$name/$m"
    if [ ! -f "$prep/events/frames.csv" ]; then
      "$BUILD/tools/evortho" prepare "$seq" -o "$prep" --method "$m" --fusion none \
        --spacing 1 >"$OUT/$name.$m.log" 2>&1
    fi
    args+=("$m=$prep/events")
  done
  "$BUILD/bench/eval_frames" "$seq" "${args[@]}"
done
