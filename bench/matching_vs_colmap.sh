#!/usr/bin/env bash
# The matching diagnostic (issue 22) against COLMAP 3.8 (CPU): per candidate
# pair, evortho's FLANN / brute-force / guided counts (bench/matching_diagnostic)
# beside COLMAP's verified inliers and model (bench/colmap_pairs.py), and the
# issue's ratios (>= 90 % of COLMAP's verified pairs, >= 80 % of its inliers),
# on all pairs COLMAP verifies and on evortho's candidate pairs. Not a test.
#   bench/matching_vs_colmap.sh IMAGES_DIR [BUILD_DIR] [THREADS] [COLMAP_DB]
# Without COLMAP_DB, runs feature_extractor + $MATCHER (spatial_matcher by
# default; exhaustive_matcher for small sets; `candidates` = matches_importer
# on evortho's candidate pairs only, much cheaper than COLMAP's 50 spatial
# neighbours) with the options of bench/sfm_vs_colmap.sh; pass the database
# that script kept to skip that.
# WORK=DIR reuses an evortho feature cache (e.g. sfm_vs_colmap's evortho_work).
set -euo pipefail
IMAGES=${1:?usage: $0 IMAGES_DIR [BUILD_DIR] [THREADS] [COLMAP_DB]}
BUILD=${2:-build}
THREADS=${3:-2}
DB=${4:-}
MATCHER=${MATCHER:-spatial_matcher}
HERE=$(cd "$(dirname "$0")" && pwd)
OUT=$(mktemp -d /tmp/matching_vs_colmap.XXXXXX)
WORK=${WORK:-$OUT/evortho_work}
[ -x "$BUILD/bench/matching_diagnostic" ] || { echo "build bench/matching_diagnostic first"; exit 1; }
load() { echo "$1 $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"; }

echo "images: $IMAGES ($(ls "$IMAGES" | wc -l) files), threads: $THREADS, out: $OUT"
load start
colmap_features() {
  /usr/bin/time -f "colmap feature_extractor: wall %e s, cpu %U+%S s, peak %M KB" \
    colmap feature_extractor --database_path "$DB" --image_path "$IMAGES" \
    --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0 \
    --SiftExtraction.num_threads "$THREADS" > "$OUT/colmap_features.log" 2>&1
}
colmap_matcher() {  # $MATCHER, or evortho's candidate pairs (MATCHER=candidates)
  local cmd=("$MATCHER")
  if [ "$MATCHER" = candidates ]; then
    awk -F, 'NR > 1 && $3 == "flann" {print $1, $2}' "$WORK/matching_diagnostic.csv" > "$OUT/pairs.txt"
    cmd=(matches_importer --match_list_path "$OUT/pairs.txt" --match_type pairs)
  fi
  /usr/bin/time -f "colmap ${cmd[0]}: wall %e s, cpu %U+%S s, peak %M KB" \
    colmap "${cmd[@]}" --database_path "$DB" --SiftMatching.use_gpu 0 \
    --SiftMatching.num_threads "$THREADS" > "$OUT/colmap_matcher.log" 2>&1
  tail -1 "$OUT/colmap_matcher.log"
}
diagnostic() {
  /usr/bin/time -f "matching_diagnostic: wall %e s, cpu %U+%S s, peak %M KB" \
    "$BUILD/bench/matching_diagnostic" "$IMAGES" "$WORK" --threads "$THREADS" \
    > "$OUT/diagnostic.log" 2>&1
  grep -v '^\[' "$OUT/diagnostic.log"
  load "diagnostic done"
}

if [ -n "$DB" ]; then
  diagnostic
else
  command -v colmap >/dev/null || { echo "colmap not installed (apt-get install colmap)"; exit 1; }
  DB=$OUT/colmap.db
  if [ "$MATCHER" = candidates ]; then  # the pair list comes from the diagnostic
    colmap_features &
    diagnostic
    wait
  else
    colmap_features
    diagnostic
  fi
  tail -1 "$OUT/colmap_features.log"
  colmap_matcher
  load "colmap done"
fi
echo "COLMAP database: $DB"

python3 "$HERE/colmap_pairs.py" "$DB" --csv "$OUT/colmap_pairs.csv" \
  --evortho "$WORK/matching_diagnostic.csv"
echo "per pair: $OUT/colmap_pairs.csv (COLMAP), $WORK/matching_diagnostic.csv (evortho)"
