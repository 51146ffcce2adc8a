#!/usr/bin/env bash
# Speed and memory of evortho's SfM against COLMAP 3.8 (CPU) on one image
# folder, in one run on the same machine. Not a test: needs `colmap`
# (apt-get install colmap) and a built bench/sfm_bench.
#   bench/sfm_vs_colmap.sh [IMAGES_DIR] [BUILD_DIR] [THREADS]
# Prints wall time, CPU time (user+sys) and peak RSS of both, the number of
# registered images and the ratio. Both start without caches. The load
# average is printed at the start and after each program; the COLMAP database
# ($OUT/colmap.db) is kept for bench/matching_vs_colmap.sh.
set -euo pipefail
IMAGES=${1:-../shared/data/caliterra_small/images}
BUILD=${2:-build}
THREADS=${3:-2}
OUT=$(mktemp -d /tmp/sfm_vs_colmap.XXXXXX)
command -v colmap >/dev/null || { echo "colmap not installed (apt-get install colmap)"; exit 1; }
[ -x "$BUILD/bench/sfm_bench" ] || { echo "build bench/sfm_bench first (make -C $BUILD sfm_bench)"; exit 1; }

measure() {  # name, command... -> $OUT/name.time
  local name=$1; shift
  /usr/bin/time -f "%e %U %S %M" -o "$OUT/$name.time" "$@" > "$OUT/$name.log" 2>&1
}
sum_times() {  # files... -> "wall cpu max_rss_mb"
  awk '{w+=$1; c+=$2+$3; if ($4>m) m=$4} END {printf "%.1f %.1f %.0f", w, c, m/1024}' "$@"
}

echo "images: $IMAGES ($(ls "$IMAGES" | wc -l) files), threads: $THREADS, out: $OUT"
echo "start $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"
OMP_NUM_THREADS=$THREADS measure evortho "$BUILD/bench/sfm_bench" "$IMAGES" "$OUT/evortho_work" --no-direct
echo "evortho done $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"
EV_REG=$(grep -o 'registered [0-9]*/[0-9]*' "$OUT/evortho.log" | tail -1 | awk '{print $2}')
EV_RMSE=$(grep -o 'rmse_px [0-9.]*' "$OUT/evortho.log" | tail -1 | awk '{print $2}')

DB=$OUT/colmap.db
mkdir -p "$OUT/colmap_sparse"
measure colmap_features colmap feature_extractor --database_path "$DB" --image_path "$IMAGES" \
  --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads "$THREADS"
measure colmap_matcher colmap spatial_matcher --database_path "$DB" --SiftMatching.use_gpu 0 \
  --SiftMatching.num_threads "$THREADS"
measure colmap_mapper colmap mapper --database_path "$DB" --image_path "$IMAGES" \
  --output_path "$OUT/colmap_sparse" --Mapper.num_threads "$THREADS"
echo "colmap done $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"
COLMAP_REG=0
COLMAP_ERR=nan
for m in "$OUT"/colmap_sparse/*/; do
  [ -d "$m" ] || continue
  colmap model_analyzer --path "$m" > "$OUT/colmap_analyzer.log" 2>&1 || true
  r=$(grep -o 'Registered images: [0-9]*' "$OUT/colmap_analyzer.log" | awk '{print $3}')
  if [ "${r:-0}" -gt "$COLMAP_REG" ]; then
    COLMAP_REG=$r
    COLMAP_ERR=$(grep -o 'Mean reprojection error: [0-9.]*' "$OUT/colmap_analyzer.log" | awk '{print $4}')
  fi
done

read -r EV_WALL EV_CPU EV_RSS <<< "$(sum_times "$OUT/evortho.time")"
read -r CM_WALL CM_CPU CM_RSS <<< "$(sum_times "$OUT"/colmap_*.time)"
echo "stage          wall_s  cpu_s  peak_rss_mb  registered  reprojection"
printf "evortho        %6s %6s %12s %11s  RMSE %s px\n" "$EV_WALL" "$EV_CPU" "$EV_RSS" "$EV_REG" "$EV_RMSE"
for s in features matcher mapper; do
  read -r w c m <<< "$(sum_times "$OUT/colmap_$s.time")"
  printf "colmap %-8s %6s %6s %12s\n" "$s" "$w" "$c" "$m"
done
printf "colmap total   %6s %6s %12s %11s  mean %s px\n" "$CM_WALL" "$CM_CPU" "$CM_RSS" "$COLMAP_REG" "$COLMAP_ERR"
awk -v a="$CM_WALL" -v b="$EV_WALL" -v c="$CM_CPU" -v d="$EV_CPU" \
  'BEGIN {printf "speed-up (COLMAP / evortho): wall %.2fx, cpu %.2fx\n", a/b, c/d}'
