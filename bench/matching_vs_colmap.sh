#!/usr/bin/env bash
# The matching diagnostic (issue 22) against COLMAP 3.8 (CPU): per candidate
# pair, evortho's FLANN / brute-force / guided counts (bench/matching_diagnostic)
# beside COLMAP's verified inliers and model (bench/colmap_pairs.py), and the
# issue's ratios (>= 90 % of COLMAP's verified pairs, >= 80 % of its inliers),
# on all pairs COLMAP verifies and on evortho's candidate pairs. Not a test.
#   bench/matching_vs_colmap.sh IMAGES_DIR [BUILD_DIR] [THREADS]
# Environment (all optional):
#   OUT=DIR        results (default a new /tmp/matching_vs_colmap.*); a step
#                  whose output is already there is skipped, so a re-run resumes
#   COLMAP_DB=FILE database (default OUT/colmap.db); an existing one with
#                  matches (e.g. the one bench/sfm_vs_colmap.sh keeps) is used as is
#   WORK=DIR       evortho work dir (default OUT/evortho_work; feature cache,
#                  matching_diagnostic.csv)
#   MATCHER=NAME   spatial_matcher (default, COLMAP picks its pairs: 50
#                  neighbours), exhaustive_matcher (small sets), or candidates:
#                  matches_importer on evortho's candidate pairs only
#   PAIR_STRIDE=K  with MATCHER=candidates, every K-th candidate pair (default 1)
# COLMAP runs with the options of bench/sfm_vs_colmap.sh.
set -euo pipefail
IMAGES=${1:?usage: $0 IMAGES_DIR [BUILD_DIR] [THREADS]}
BUILD=${2:-build}
THREADS=${3:-2}
HERE=$(cd "$(dirname "$0")" && pwd)
OUT=${OUT:-$(mktemp -d /tmp/matching_vs_colmap.XXXXXX)}
mkdir -p "$OUT"
DB=${COLMAP_DB:-$OUT/colmap.db}
WORK=${WORK:-$OUT/evortho_work}
MATCHER=${MATCHER:-spatial_matcher}
PAIR_STRIDE=${PAIR_STRIDE:-1}
[ -x "$BUILD/bench/matching_diagnostic" ] || { echo "build bench/matching_diagnostic first"; exit 1; }
load() { echo "$1 $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"; }
db_rows() {  # table -> row count (0 without a database)
  [ -f "$DB" ] || { echo 0; return; }
  python3 -c "import sqlite3, sys; print(sqlite3.connect(sys.argv[1]).execute('SELECT count(*) FROM $1').fetchone()[0])" "$DB"
}

colmap_features() {
  /usr/bin/time -f "colmap feature_extractor: wall %e s, cpu %U+%S s, peak %M KB" \
    colmap feature_extractor --database_path "$DB" --image_path "$IMAGES" \
    --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0 \
    --SiftExtraction.num_threads "$THREADS" > "$OUT/colmap_features.log" 2>&1
  tail -1 "$OUT/colmap_features.log"
}
colmap_matcher() {
  local cmd=("$MATCHER")
  if [ "$MATCHER" = candidates ]; then
    awk -F, -v k="$PAIR_STRIDE" 'NR > 1 && $3 == "flann" && n++ % k == 0 {print $1, $2}' \
      "$WORK/matching_diagnostic.csv" > "$OUT/pairs.txt"
    echo "COLMAP matches $(wc -l < "$OUT/pairs.txt") of evortho's candidate pairs (every ${PAIR_STRIDE})"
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
}

echo "images: $IMAGES ($(ls "$IMAGES" | wc -l) files), threads: $THREADS, out: $OUT, COLMAP database: $DB"
load start
if [ "$(db_rows keypoints)" = 0 ]; then
  command -v colmap >/dev/null || { echo "colmap not installed (apt-get install colmap)"; exit 1; }
  colmap_features
  load "colmap features done"
fi
if [ ! -s "$WORK/matching_diagnostic.csv" ]; then
  diagnostic
  load "diagnostic done"
fi
grep -v '^\[' "$OUT/diagnostic.log" 2>/dev/null || echo "(diagnostic log not in $OUT)"
if [ "$MATCHER" = candidates ] || [ "$(db_rows two_view_geometries)" = 0 ]; then  # COLMAP skips pairs it has
  colmap_matcher
  load "colmap matching done"
fi

python3 "$HERE/colmap_pairs.py" "$DB" --csv "$OUT/colmap_pairs.csv" \
  --evortho "$WORK/matching_diagnostic.csv"
echo "per pair: $OUT/colmap_pairs.csv (COLMAP), $WORK/matching_diagnostic.csv (evortho)"
