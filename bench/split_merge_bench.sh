#!/usr/bin/env bash
# Split-merge vs single build on a simulated RGB survey (issue 17, docs/scale.md):
#   bench/split_merge_bench.sh [EVORTHO] [WORK] [LINES] [PARTS] [RESOLUTION] [OVERLAP_M]
# Simulates LINES lines of 150 m (RGB 512x384 at 2 Hz, events off), builds it
# in one process and as a PARTS-part plan (build-part each, align, balance,
# merge-tile, finish), and prints wall / CPU time and peak RSS of each step,
# the merge with 1 and 2 processes, both mosaics against the truth, and the
# seams (build/bench/survey_seams: part vs part shifts at the borders before
# and after the alignment, exposure steps). RESOLUTION defaults to 0.1 m (the
# survey preset's GSD is 0.106 m at 38 m; 0.05 oversamples it), OVERLAP_M to
# 10 m. Timings are only comparable on an idle machine: the load average is
# printed beside them.
set -euo pipefail
evortho=${1:-build/tools/evortho}
work=${2:-/tmp/evortho_split_merge_bench}
lines=${3:-6}
parts=${4:-4}
res=${5:-0.1}
overlap=${6:-10}
seams=$(dirname "$(realpath "$evortho")")/../bench/survey_seams
evortho=$(realpath "$evortho")
mkdir -p "$work"
cd "$work"
t() { /usr/bin/time -f "%e s wall, %U+%S s CPU, %M KB peak RSS; load $(cut -d' ' -f1-3 /proc/loadavg)" "$@"; }
if [ ! -d seq ]; then
  "$evortho" -q simulate --preset survey --lines "$lines" --line-length 150 --rgb-rate 2 \
    --event-width 32 --event-height 24 --event-window 0.02 --no-truth-frames -o seq
fi
awk '/^cam1:/ {f = 1; print "cam0:"; next} f && /^[^ ]/ {f = 0} f && !/T_cn_cnm1|rostopic|^    - \[/' \
  seq/calib.yaml > rgb.yaml
echo "frames: $(ls seq/rgb/*.png | wc -l); load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "== single build"
t "$evortho" -q build seq/rgb --gnss seq/gnss.csv --camera rgb.yaml --resolution "$res" \
  --tile-size 256 -o single.tif --force --overwrite --no-report > /dev/null
echo "== plan"
t "$evortho" -q plan seq/rgb --gnss seq/gnss.csv --camera rgb.yaml -o plan --parts "$parts" \
  --overlap-m "$overlap" --resolution "$res" --tile-size 256 --show > plan.txt
cat plan.txt
for k in $(seq 0 $((parts - 1))); do
  echo "== build-part $k"
  t "$evortho" -q --threads 2 build-part plan "$k" > /dev/null
done
echo "== align"
t "$evortho" -q align plan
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
gsd=$(awk '/intrinsics/ {gsub(/[\[\],]/, " "); print 38 / $2}' rgb.yaml)
[ -x "$seams" ] && "$seams" plan merged.tif single.tif "$gsd"
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
