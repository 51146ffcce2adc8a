#!/usr/bin/env bash
# Runs the bad-output, signal and bad-input cases of docs/reliability.md
# ("Bad inputs and outputs") and prints the table: exit code, the message,
# and what the run left on disk (files created, changed or removed).
#   scripts/reliability_cases.sh [BUILD_DIR] > table.md
# Needs the evortho CLI and bench/make_invalid_events in BUILD_DIR (default
# build). Takes a few minutes (direct builds at 0.5 m/px of three images).
set -u
cd "$(dirname "$0")/.."
BUILD=${1:-build}
BIN=$(realpath "$BUILD/tools/evortho")
MAKE_INVALID=$(realpath "$BUILD/bench/make_invalid_events")
SRC=$(pwd)/examples/caliterra
W=$(mktemp -d /tmp/evortho_reliability.XXXXXX)
S=$(mktemp -d /tmp/evortho_reliability_snap.XXXXXX)  # snapshots, outside W
trap 'rm -rf "$W" "$S"' EXIT
cd "$W"

# ---------------------------------------------------------------- fixtures
frames() {  # frames DIR [N]: N caliterra images (copies)
  mkdir -p "$1"
  for i in $(seq 0 $((${2:-3} - 1))); do cp "$SRC/IMG_93$((62 + i)).jpg" "$1/"; done
}
frames F
frames F_force
frames F_trunc
half=$(($(stat -c %s F_trunc/IMG_9363.jpg) / 2))
head -c $half "$SRC/IMG_9363.jpg" > F_trunc/IMG_9363.jpg
frames F_corrupt
python3 - F_corrupt/IMG_9363.jpg <<'EOF'
import sys
p = sys.argv[1]
b = open(p, 'rb').read()
open(p, 'wb').write(b[:-2] + b'\x12\x34\x56' + b[-2:])  # bytes before EOI
EOF
frames F_deg
printf 'EPSG:32614\nIMG_9362.jpg -98.0901 30.1701 350\nIMG_9363.jpg -98.0902 30.1701 350\nIMG_9364.jpg -98.0903 30.1701 350\n' > F_deg/geo.txt
frames F_same
printf 'EPSG:4326\nIMG_9362.jpg -98.09 30.17 350\nIMG_9363.jpg -98.09 30.17 350\nIMG_9364.jpg -98.09 30.17 350\n' > F_same/geo.txt
frames F_dup
printf 'file,t\nIMG_9362.jpg,1\nIMG_9363.jpg,2\nIMG_9362.jpg,3\n' > F_dup/frames.csv
frames F_cam
printf 'cam0: {camera_model: pinhole, intrinsics: [500, 500, 320, 240], resolution: [640, 480]}\n' > F_cam/camera.yaml
printf 'file;lat;lon;alt\nIMG_9362.jpg;30.17;-98.09;350\n' > semicolon.csv
frames F_sig
echo "my notes" > notes.txt
"$BIN" -q simulate --preset tiny -o seq > /dev/null 2>&1
mkdir -p seq_bad
for e in seq/*; do [ "$(basename "$e")" = events.h5 ] || ln -s "$(realpath "$e")" seq_bad/; done
"$MAKE_INVALID" seq/events.h5 seq_bad/events.h5 200 > /dev/null
frames F_earlier
"$BIN" -q build F_earlier -o earlier.tif --mode direct --resolution 0.5 > /dev/null 2>&1

# ---------------------------------------------------------------- runner
snapshot() { find . -path ./log -prune -o -printf '%p %s %T@\n' | sort; }
# What changed on disk between two snapshots, as "new: a, b; changed: c; removed: d".
diffsnap() {
  local new changed removed
  new=$(comm -13 <(cut -d' ' -f1 "$1" | sort) <(cut -d' ' -f1 "$2" | sort) | grep -v '^\.$' |
        sed 's|^\./||' | awk -F/ '{ if (NF > 2) print $1 "/" $2 "/..."; else print }' | sort -u |
        head -6 | paste -sd, - | sed 's/,/, /g')
  removed=$(comm -23 <(cut -d' ' -f1 "$1" | sort) <(cut -d' ' -f1 "$2" | sort) | sed 's|^\./||' |
            head -4 | paste -sd, - | sed 's/,/, /g')
  changed=$(join <(sort "$1") <(sort "$2") -j1 -o 1.1,1.2,1.3,2.2,2.3 2>/dev/null |
            awk '$2 != $4 || $3 != $5 { print $1 }' | grep -v '^\.$' | sed 's|^\./||' |
            while read -r p; do [ -d "$p" ] || echo "$p"; done | head -4 | paste -sd, - | sed 's/,/, /g')
  local out=""
  [ -n "$new" ] && out="new: $new"
  [ -n "$changed" ] && out="${out:+$out; }changed: $changed"
  [ -n "$removed" ] && out="${out:+$out; }removed: $removed"
  echo "${out:-nothing}"
}
# The line that says what happened: error / warning / cancelled, else the last line.
message() {
  local m
  m=$(grep -m1 -E '^evortho [a-z-]+: (error|cancelled)' log)
  [ -z "$m" ] && m=$(grep -m1 -E "$1" log)
  [ -z "$m" ] && m=$(grep -v '^\[' log | grep -v '^ ' | tail -1)
  case "$m" in *Killed*) m="(none: SIGKILL cannot be caught)" ;; esac
  echo "$m" | sed "s|$W/||g; s|$W|.|g; s|$(dirname "$SRC")/||g" | cut -c1-320 | sed 's/|/\\|/g'
}
N=0
# case "description" "before (issue 18)" "grep for the message" command...
# (SHOW="text" before it replaces the command shown.)
case_() {
  local what=$1 before=$2 pattern=$3
  shift 3
  snapshot > "$S/before"
  "$@" > log 2>&1
  local rc=$?
  snapshot > "$S/after"
  N=$((N + 1))
  local cmd=${SHOW:-$*}
  SHOW=
  cmd=$(echo "$cmd" | sed "s|$BIN|evortho|g; s|$W/||g; s|$W|.|g")
  echo "| $N | $what | \`$cmd\` | $rc | $(message "$pattern") | $(diffsnap "$S/before" "$S/after") | $before |"
}
# Starts a direct 1 cm/px build of F_sig, waits for the mosaic's temporary
# file, sends the signal, waits.
interrupt() {
  (
    "$BIN" build F_sig -o sig.tif --mode direct --resolution 0.01 &
    pid=$!
    for _ in $(seq 600); do ls -a | grep -q '^\.sig\.tif\.tmp' && break; sleep 0.1; done
    kill -"$1" $pid
    wait $pid
  )
}

B="$BIN build"
D="--mode direct --resolution 0.5"
ERR='error|cancelled|must be|warning'
echo "| # | case | command | exit | message | left on disk | before (issue 18) |"
echo "|---|---|---|---|---|---|---|"
# Outputs
case_ "-o names a device node" "device replaced by a GeoTIFF (as root)" "$ERR" $B F -o /dev/null $D
case_ "-o names an input image" "JPEG overwritten" "$ERR" $B F -o F/IMG_9362.jpg $D
case_ "-o names an input image, --force --overwrite" "JPEG overwritten" "$ERR" $B F -o F/IMG_9362.jpg $D --force --overwrite
case_ "-o names the frames folder" "failed after the whole build: 'cannot move finished file into place: Success'" "$ERR" $B F -o F $D
case_ "-o names another folder" "failed after the whole build" "$ERR" $B F -o "$W" $D
case_ "-o inside the frames folder" "written; read back as an image by the next build" "$ERR" $B F -o F/m.tif $D
case_ "-o inside the frames folder, --force" "written" "$ERR" $B F_force -o F_force/m.tif $D --force
case_ "-o names a file that is not a GeoTIFF" "replaced (not in issue 18)" "$ERR" $B F -o notes.txt $D
case_ "-o names a file that is not a GeoTIFF, --overwrite" "replaced (not in issue 18)" "$ERR" $B F -o notes.txt $D --overwrite
case_ "-o names an earlier mosaic" "replaced atomically (not in issue 18)" "$ERR" $B F -o earlier.tif $D
case_ "-o in a missing folder" "refused (not in issue 18)" "$ERR" $B F -o missing/m.tif $D
case_ "prepare -o names the sequence folder" "SEQ/rgb/ frames replaced by remapped ones" "$ERR" $BIN prepare seq -o seq
# Signals
SHOW="build F_sig -o sig.tif --mode direct --resolution 0.01; kill -INT when .sig.tif.tmp* exists"
case_ "SIGINT while the mosaic is written" "exit 130, clean" "cancelled" interrupt INT
SHOW="(as above) kill -TERM"
case_ "SIGTERM while the mosaic is written" "killed: hidden 18 MB .m.tif.tmp<pid>.tif left" "cancelled" interrupt TERM
SHOW="(as above) kill -HUP"
case_ "SIGHUP while the mosaic is written" "killed: temporary left" "cancelled" interrupt HUP
SHOW="(as above) kill -KILL"
case_ "SIGKILL while the mosaic is written" "temporary left forever (pid in its name)" "cancelled" interrupt KILL
case_ "rerun after the SIGKILL" "temporary stays" "removed" $B F_sig -o sig.tif $D
# Inputs
case_ "a JPEG truncated to half" "used silently (grey half), even with --strict" "$ERR" $B F_trunc -o trunc.tif $D
case_ "a JPEG truncated to half, --strict" "used silently" "$ERR" $B F_trunc -o trunc2.tif $D --strict
case_ "corrupt JPEG data (bytes before EOI)" "libjpeg warning on stderr naming no file (not in issue 18)" "$ERR" $B F_corrupt -o corrupt.tif $D
case_ "corrupt JPEG data, --strict" "used (not in issue 18)" "$ERR" $B F_corrupt -o corrupt2.tif $D --strict
case_ "degrees under a UTM code in geo.txt" "exit 0, mosaic near the equator" "$ERR" $B F_deg -o deg.tif $D
case_ "all cameras at one position" "used silently" "$ERR" $B F_same -o same.tif $D
case_ "all cameras at one position, --strict" "used" "$ERR" $B F_same -o same2.tif $D --strict
case_ "--ground-alt nan" "ignored" "$ERR" $B F -o m.tif --ground-alt nan
case_ "--gnss-sigma inf" "accepted" "$ERR" $B F -o m.tif --gnss-sigma inf
case_ "--resolution nan" "refused (not in issue 18)" "$ERR" $B F -o m.tif --resolution nan
case_ "--tile-size 8192 (help said <= 8192)" "failed later: limit is 4096" "$ERR" $B F -o m.tif --tile-size 8192
case_ "--threads 9999" "accepted: 882 MB instead of 105 MB" "$ERR" $BIN --threads 9999 build F -o threads.tif $D
case_ "prepare --window nan" "(not in issue 18)" "$ERR" $BIN prepare seq -o prep_nan --window nan
case_ "frames.csv lists one image twice" "accepted" "$ERR" $B F_dup -o dup.tif $D
case_ "camera.yaml of another resolution" "false 'images have no EXIF GPS' error" "$ERR" $B F_cam -o cam.tif $D
case_ "semicolon-separated GNSS CSV" "'unknown CRS'" "$ERR" $B F -o semi.tif --gnss semicolon.csv $D
case_ "HDF5 events: x beyond the sensor, p = 5 (inspect)" "passed silently" "invalid|$ERR" $BIN inspect seq_bad/events.h5
case_ "HDF5 events: x beyond the sensor, p = 5 (prepare)" "passed silently" "$ERR" $BIN prepare seq_bad -o prep_bad --fusion mean --max-frames 3
case_ "the same, prepare --strict (fails after creating folders)" "empty rgb/ and events/ left" "$ERR" $BIN prepare seq_bad -o prep_strict --fusion mean --max-frames 3 --strict
