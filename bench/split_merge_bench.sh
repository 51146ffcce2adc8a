#!/usr/bin/env bash
# Split-merge vs single build on a simulated RGB survey (issue 17, docs/scale.md):
#   bench/split_merge_bench.sh [EVORTHO] [WORK] [LINES] [PARTS]
# Simulates LINES lines of 150 m (RGB 512x384 at 2 Hz, events off), builds it
# in one process and as a PARTS-part plan through run-plan -j 2, and prints
# wall time and peak RSS of each step, the merge at -j 1 and -j 2, and both
# mosaics against the truth.
set -euo pipefail
evortho=${1:-build/tools/evortho}
work=${2:-/tmp/evortho_split_merge_bench}
lines=${3:-6}
parts=${4:-4}
evortho=$(realpath "$evortho")
mkdir -p "$work"
cd "$work"
t() { /usr/bin/time -f "%e s wall, %M KB peak RSS" "$@"; }
if [ ! -d seq ]; then
  "$evortho" -q simulate --preset survey --lines "$lines" --line-length 150 --rgb-rate 2 \
    --event-width 32 --event-height 24 --event-window 0.02 --no-truth-frames -o seq
fi
awk '/^cam1:/ {f = 1; print "cam0:"; next} f && /^[^ ]/ {f = 0} f && !/T_cn_cnm1|rostopic|^    - \[/' \
  seq/calib.yaml > rgb.yaml
echo "frames: $(ls seq/rgb/*.png | wc -l); load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "== single build"
t "$evortho" -q build seq/rgb --gnss seq/gnss.csv --camera rgb.yaml --resolution 0.05 \
  --tile-size 256 -o single.tif --force --overwrite --no-report > /dev/null
echo "== plan"
t "$evortho" -q plan seq/rgb --gnss seq/gnss.csv --camera rgb.yaml -o plan --parts "$parts" \
  --resolution 0.05 --tile-size 256 > plan.txt
cat plan.txt
for k in $(seq 0 $((parts - 1))); do
  echo "== build-part $k"
  t "$evortho" -q --threads 2 build-part plan "$k" > /dev/null
done
echo "== balance"
t "$evortho" -q balance plan
tiles=$(python3 -c 'import json; g = json.load(open("plan/plan.json"))["grid"]; print(g["tiles_x"] * g["tiles_y"])')
echo "== merge-tile, 1 process ($tiles tiles)"
t "$evortho" -q --threads 1 merge-tile plan $(seq 0 $((tiles - 1))) > /dev/null
echo "== merge-tile, 2 processes"
half=$((tiles / 2))
start=$(date +%s.%N)
"$evortho" -q --threads 1 merge-tile plan $(seq 0 $((half - 1))) > /dev/null &
"$evortho" -q --threads 1 merge-tile plan $(seq "$half" $((tiles - 1))) > /dev/null
wait
echo "$(python3 -c "print(round($(date +%s.%N) - $start, 2))") s wall"
echo "== finish"
t "$evortho" -q finish plan -o merged.tif > /dev/null
python3 -c 'import json; s = json.load(open("plan/survey.json")); print(json.dumps(s["shared_images"]))'
for m in single merged; do
  "$evortho" -q eval $m.tif -r seq/truth/world.tif --json eval_$m.json > /dev/null
  python3 - "$m" "eval_$m.json" << 'EOF'
import json, sys
e = json.load(open(sys.argv[2]))
print(f"{sys.argv[1]} vs truth: median shift {e['local_shifts']['median_m']:.4f} m, "
      f"PSNR gray {e['metrics']['psnr_gray_db']:.2f} dB, coverage {100 * e['metrics']['coverage']:.1f} %")
EOF
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
