#!/usr/bin/env bash
# Absolute accuracy grid (issue 15): scale, position and height against the
# simulator's truth, with and without the range finder, for one preset,
# GNSS noise and seed. All figures absolute unless marked "after similarity".
#
#   bench/absolute_accuracy.sh BUILD_DIR PRESET GNSS_NOISE SEED [WORK]
#
# 1. simulate --preset PRESET --light day --gnss-noise GNSS_NOISE --seed SEED
# 2. prepare (rgb frames in the event camera; frames.csv has range columns)
# 3. build three copies of PREP/rgb (images linked, not copied):
#      range    as prepared (range finder prior on)
#      norange  frames.csv without the range columns
#      noacc    no range and geo.csv without the accuracy columns
# 4. eval-poses (absolute + similarity) and eval --geo against truth/world.tif;
#    prints one line per variant and writes WORK/SEED/summary.tsv. The
#    cameras' heights above ground are compared too (eval-poses --ground-alt
#    from the report, --true-ground-alt from truth/meta.json).
# VARIANTS="range norange noacc" (default) picks the builds.
set -euo pipefail
BUILD=${1:?usage: $0 BUILD_DIR PRESET GNSS_NOISE SEED [WORK]}
PRESET=${2:?preset}
NOISE=${3:?gnss noise}
SEED=${4:?seed}
WORK=${5:-/tmp/absacc}/$PRESET-$NOISE-$SEED
EVO="$BUILD/tools/evortho"
mkdir -p "$WORK"
SEQ=$WORK/seq PREP=$WORK/prep
[ -f "$SEQ/truth/poses.csv" ] || "$EVO" -q simulate --preset "$PRESET" --light day --gnss-noise "$NOISE" \
  --seed "$SEED" -o "$SEQ" > "$WORK/simulate.log" 2>&1
[ -f "$PREP/rgb/frames.csv" ] || "$EVO" -q prepare "$SEQ" -o "$PREP" > "$WORK/prepare.log" 2>&1

variant() {  # NAME: a frames folder WORK/NAME linking PREP/rgb's images
  local d=$WORK/$1
  rm -rf "$d"
  mkdir -p "$d"
  for f in "$PREP"/rgb/*.png; do ln -s "$f" "$d/"; done
  cp "$PREP/rgb/camera.yaml" "$d/"
  case $1 in
    range) cp "$PREP/rgb/frames.csv" "$PREP/rgb/geo.csv" "$d/" ;;
    norange) cut -d, -f1,2 "$PREP/rgb/frames.csv" > "$d/frames.csv"; cp "$PREP/rgb/geo.csv" "$d/" ;;
    noacc) cut -d, -f1,2 "$PREP/rgb/frames.csv" > "$d/frames.csv"; cut -d, -f1-4 "$PREP/rgb/geo.csv" > "$d/geo.csv" ;;
  esac
}

printf "variant\tregistered\tlayout_scale_ppm\tcentre_rmse_m\theight_bias_m\tagl_bias_m\tagl_ratio_ppm\tground_error_m\tcentre_rmse_after_sim_m\treported_scale_sigma_pct\tmosaic_scale_ppm\tmosaic_rot_deg\tmosaic_shift_median_m\tshift_after_offset_m\twall_s\n" \
  > "$WORK/summary.tsv"
TRUE_GROUND=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["options"]["ground_height_m"])' "$SEQ/truth/meta.json")
for v in ${VARIANTS:-range norange noacc}; do
  variant $v
  out=$WORK/$v.tif
  start=$(date +%s.%N)
  "$EVO" -q build "$WORK/$v" -o "$out" --resolution auto > "$WORK/$v.build.log" 2>&1 ||
    { echo "$v: build failed (see $WORK/$v.build.log)"; continue; }
  wall=$(echo "$(date +%s.%N) - $start" | bc)
  ground=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["output"]["ground_alt_m"])' "$out.report.json")
  "$EVO" -q eval-poses "$WORK/$v" -e "$out.work/poses.csv" -t "$SEQ/truth/poses.csv" --sensor events \
    --similarity --ground-alt "$ground" --true-ground-alt "$TRUE_GROUND" \
    --json "$WORK/$v.poses.json" > "$WORK/$v.poses.txt" 2>&1 || true
  "$EVO" -q eval "$out" -r "$SEQ/truth/world.tif" --geo --json "$WORK/$v.geo.json" > "$WORK/$v.geo.txt" 2>&1 || true
  python3 - "$WORK" "$v" "$out" "$wall" >> "$WORK/summary.tsv" <<'EOF'
import json, sys
work, v, out, wall = sys.argv[1:5]
def load(p):
    try:
        return json.load(open(p))
    except Exception:
        return {}
p = load(f"{work}/{v}.poses.json"); g = load(f"{work}/{v}.geo.json"); r = load(out + ".report.json")
a = p.get("absolute", {}); s = p.get("after_similarity", {}); ag = a.get("above_ground", {})
sfm = r.get("sfm", {}); du = sfm.get("datum_uncertainty", {})
sim = g.get("similarity", {}) or {}; loc = g.get("local_shifts", {}) or {}
def f(x, fmt="%.4f"):
    return fmt % x if isinstance(x, (int, float)) else "nan"
print("\t".join([v, "%s/%s" % (sfm.get("num_registered", "?"), sfm.get("num_images", "?")),
                 f(a.get("layout_scale_ppm"), "%.0f"), f(a.get("centre_rmse_m")), f(a.get("height_bias_m")),
                 f(ag.get("bias_m")), f(ag.get("ratio_ppm"), "%.0f"), f(ag.get("ground_error_m")),
                 f(s.get("centre_rmse_m")), f(du.get("scale_sigma_percent"), "%.3f"), f(sim.get("scale_ppm"), "%.0f"),
                 f(sim.get("rotation_deg"), "%.2f"), f(sim.get("absolute_median_shift_m")), f(loc.get("median_m")),
                 "%.0f" % float(wall)]))
EOF
done
echo "== $PRESET $NOISE seed $SEED (load average: $(cut -d' ' -f1-3 /proc/loadavg))"
column -t -s$'\t' "$WORK/summary.tsv"
