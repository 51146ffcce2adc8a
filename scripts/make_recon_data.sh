#!/usr/bin/env bash
# Training and held-out data for the learned event reconstruction (issue 19,
# scripts/train_recon.py, docs/events.md "Learned reconstruction").
#
#   scripts/make_recon_data.sh OUT [train|heldout|all]
#
# train: short straight flights (320x180 event sensor) whose RGB camera runs at
# 200 Hz only so that the simulator writes the exact intensity at the event
# camera (truth/cam0) every 5 ms, i.e. at the end of every voxel-grid window;
# the RGB images themselves are 32x24 and unused. Worlds, lights, speeds,
# heights, headings and biases (contrast thresholds) vary from row to row.
# heldout: seeds the training never sees, the other raster (pix4d) as a world
# the network never saw, normal RGB, events over the whole flight: the input of
# `evortho prepare` + bench/eval_prepare (frames against the truth).
# Deterministic: every row fixes its seed. The shipped model was trained on
# rows t00-t15 (the others were not simulated in time on the shared machine).
set -euo pipefail
OUT=${1:?usage: make_recon_data.sh OUT [train|heldout|all]}
WHICH=${2:-all}
BIN=${EVORTHO_BIN:-$(dirname "$0")/../build/tools/evortho}
RASTERS=${EVORTHO_RASTERS:-/work/shared/data/rasters}
JOBS=${JOBS:-2}
mkdir -p "$OUT/train" "$OUT/heldout"

# name seed light speed altitude bias heading world buildings
TRAIN="
t00 11 day   6 35 50   0 procedural 0
t01 12 night 5 30 20  90 procedural 0
t02 13 hdr   7 40 60  30 procedural 4
t03 14 dusk  4 25 40 180 procedural 0
t04 15 day   9 45 80  60 procedural 0
t05 16 night 8 35 50 270 procedural 3
t06 17 hdr   3 20 10 120 procedural 0
t07 18 day   5 30 30 200 colorado   0
t08 19 dusk  8 40 70 300 procedural 0
t09 20 night 6 25 90  45 procedural 0
t10 21 day   7 20  0 135 procedural 5
t11 22 hdr   5 35 50 225 colorado   0
t12 23 day   3 40 100 315 procedural 0
t13 24 night 4 45 30  10 colorado   0
t14 25 dusk  6 30 60 100 procedural 2
t15 26 day   8 25 40 250 procedural 0
t16 27 hdr   9 30 20  80 procedural 0
t17 28 night 7 20 70 160 procedural 0
t18 29 day   4 35 60 340 colorado   0
t19 30 dusk  5 45 10  20 procedural 6
t20 31 day   6 20 90 110 procedural 0
t21 32 hdr   4 25 80 190 procedural 0
t22 33 night 9 40 40 290 procedural 0
t23 34 day   7 30 50  70 colorado   0
"
# Held out: never trained on (other seeds; pix4d is a world never seen).
HELDOUT="
h00 901 day   6 35 50  15 procedural 0
h01 902 night 6 35 50 105 procedural 0
h02 903 hdr   6 35 50 195 procedural 3
h03 904 dusk  5 30 30 285 procedural 0
h04 905 day   7 25 60  45 pix4d      0
h05 906 night 8 40 70 135 pix4d      0
"

world_arg() {
  case "$1" in
    colorado) echo "$RASTERS/colorado_hro_CL_1.tif" ;;
    pix4d) echo "$RASTERS/pix4d_alpha_nodata.tif" ;;
    *) echo "$1" ;;
  esac
}

sim_train() {
  read -r name seed light speed alt bias heading world bld <<<"$1"
  [ -f "$OUT/train/$name/truth/meta.json" ] && return 0
  nice -n 5 "$BIN" simulate --preset tiny --seed "$seed" --light "$light" --speed "$speed" \
    --altitude "$alt" --bias "$bias" --heading "$heading" --world "$(world_arg "$world")" \
    --buildings "$bld" --event-width 320 --event-height 180 --line-length 10 \
    --rgb-rate 200 --rgb-width 32 --rgb-height 24 -o "$OUT/train/$name" >/dev/null
  echo "train $name done"
}

sim_heldout() {
  read -r name seed light speed alt bias heading world bld <<<"$1"
  [ -f "$OUT/heldout/$name/truth/meta.json" ] && return 0
  nice -n 5 "$BIN" simulate --preset tiny --seed "$seed" --light "$light" --speed "$speed" \
    --altitude "$alt" --bias "$bias" --heading "$heading" --world "$(world_arg "$world")" \
    --buildings "$bld" --event-width 320 --event-height 180 --rgb-width 400 --rgb-height 300 \
    --line-length 40 --rgb-rate 10 -o "$OUT/heldout/$name" >/dev/null
  echo "heldout $name done"
}

export -f sim_train sim_heldout world_arg
export OUT BIN RASTERS
if [ "$WHICH" = train ] || [ "$WHICH" = all ]; then
  echo "$TRAIN" | sed '/^$/d' | xargs -P "$JOBS" -I{} bash -c 'sim_train "$@"' _ {}
fi
if [ "$WHICH" = heldout ] || [ "$WHICH" = all ]; then
  echo "$HELDOUT" | sed '/^$/d' | xargs -P "$JOBS" -I{} bash -c 'sim_heldout "$@"' _ {}
fi
