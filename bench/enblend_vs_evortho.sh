#!/usr/bin/env bash
# evortho vs enblend on the same warped frames (issue 5 speed figure).
#
#   bench/enblend_vs_evortho.sh BUILD_DIR [ROWS COLS RESOLUTION_M]
#
# 1. ortho_bench renders a synthetic survey (ROWS x COLS nadir frames of
#    640x480, cached as PNG in $WORK/frames), builds the mosaic once and
#    exports every frame warped onto the mosaic grid (exposure gains applied)
#    as cropped RGBA TIFF layers with XPOSITION/YPOSITION (untimed).
# 2. Timed: evortho's whole ortho build of the same mosaic (surface, exposure,
#    seams, render, multiband blend, DEFLATE GeoTIFF write), 2 threads.
# 3. Timed: enblend blends the exported layers into the same canvas
#    (-f WxH, DEFLATE), OpenMP with 2 threads. enblend gets the warping for
#    free, so the ratio is conservative for evortho.
# Prints wall and CPU seconds, output MP/s and the ratios; needs /usr/bin/time.
set -euo pipefail
BUILD=${1:?usage: $0 BUILD_DIR [ROWS COLS RESOLUTION_M]}
ROWS=${2:-2}
COLS=${3:-3}
RES=${4:-0.01}
WORK=${WORK:-/tmp/enblend_vs_evortho}
BENCH="$BUILD/bench/ortho_bench"
ENBLEND=${ENBLEND:-/usr/bin/enblend}
[ -x "$ENBLEND" ] || { echo "enblend not installed (apt-get install enblend); it is a benchmark peer, not a dependency"; exit 1; }
export OMP_NUM_THREADS=2
mkdir -p "$WORK"
rm -rf "$WORK/layers"

args=(--rows "$ROWS" --cols "$COLS" --resolution "$RES" --threads 2 --work "$WORK/frames")
echo "== export of the warped layers (untimed)"
"$BENCH" "${args[@]}" --out "$WORK/export.tif" --export-warped "$WORK/layers" 2>/dev/null |
  tee "$WORK/export.out"
read -r W H < <(sed -n 's/^exported .*canvas \([0-9]*\) x \([0-9]*\)).*/\1 \2/p' "$WORK/export.out")
rm -f "$WORK/export.tif"

# Seconds from /usr/bin/time -v: wall ("h:mm:ss" or "m:ss.ss") and user+sys.
wall_s() { sed -n 's/.*Elapsed (wall clock) time.*: //p' "$1" |
  awk -F: '{ s = 0; for (i = 1; i <= NF; ++i) s = s * 60 + $i; print s }'; }
cpu_s() { awk -F': ' '/User time|System time/ { s += $2 } END { print s }' "$1"; }
rss_mb() { awk -F': ' '/Maximum resident/ { printf "%.0f", $2 / 1024 }' "$1"; }

echo "== evortho build"
/usr/bin/time -v "$BENCH" "${args[@]}" --out "$WORK/evortho.tif" \
  2> "$WORK/evortho.time" | tee "$WORK/evortho.out"
echo "== enblend on $(ls "$WORK/layers" | wc -l) layers, canvas ${W}x${H}"
/usr/bin/time -v "$ENBLEND" --compression=deflate -f "${W}x${H}" -o "$WORK/enblend.tif" \
  "$WORK"/layers/*.tif 2> "$WORK/enblend.time" > "$WORK/enblend.out" || {
  tail -20 "$WORK/enblend.time"; exit 1; }

MP=$(awk -v w="$W" -v h="$H" 'BEGIN { printf "%.2f", w * h / 1e6 }')
EW=$(wall_s "$WORK/evortho.time"); EC=$(cpu_s "$WORK/evortho.time")
BW=$(wall_s "$WORK/enblend.time"); BC=$(cpu_s "$WORK/enblend.time")
echo "== output ${W}x${H} = ${MP} MP"
awk -v mp="$MP" -v ew="$EW" -v ec="$EC" -v bw="$BW" -v bc="$BC" \
    -v er="$(rss_mb "$WORK/evortho.time")" -v br="$(rss_mb "$WORK/enblend.time")" 'BEGIN {
  printf "evortho: wall %.1f s, cpu %.1f s, %.2f MP/s wall, %.2f MP per cpu-s, peak RSS %d MB\n", ew, ec, mp / ew, mp / ec, er
  printf "enblend: wall %.1f s, cpu %.1f s, %.2f MP/s wall, %.2f MP per cpu-s, peak RSS %d MB\n", bw, bc, mp / bw, mp / bc, br
  printf "ratio evortho/enblend: %.1fx (wall), %.1fx (cpu)\n", bw / ew, bc / ec
}'
