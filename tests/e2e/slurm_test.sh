#!/usr/bin/env bash
# A split-merge survey through a real one-node Slurm cluster (issue 17):
# starts munged + slurmctld + slurmd in a temporary folder
# (scripts/slurm_local.sh), plans a simulated 3-line flight into 2 parts with
# --slurm, submits PLAN/slurm/submit.sh, checks every stage ran as a Slurm
# job (job-completion log) and that the mosaic is the local runner's, byte
# for byte, and on the truth; stops the daemons it started by their pids.
# Exit 77 (skipped) when Slurm is not installed or we are not root.
set -euo pipefail
evortho=${1:?usage: slurm_test.sh EVORTHO SOURCE_DIR}
src=${2:?usage: slurm_test.sh EVORTHO SOURCE_DIR}
if ! command -v sbatch > /dev/null || ! command -v slurmctld > /dev/null || ! command -v munged > /dev/null; then
  echo "SKIPPED: Slurm is not installed (apt-get install slurm-wlm munge)"
  exit 77
fi
if [ "$(id -u)" != 0 ]; then
  echo "SKIPPED: the one-node Slurm cluster runs as root (SlurmUser=root)"
  exit 77
fi
tmp=$(mktemp -d /tmp/evortho_slurm.XXXXXX)
cleanup() {
  "$src/scripts/slurm_local.sh" stop "$tmp/slurm" || true
  rm -rf "$tmp"
}
trap cleanup EXIT
mkdir -p "$tmp/slurm"
eval "$("$src/scripts/slurm_local.sh" start "$tmp/slurm")"

"$evortho" -q simulate --preset tiny --lines 3 --line-length 60 --rgb-rate 1.5 --side-overlap 0.6 \
  --event-width 32 --event-height 24 --event-window 0.02 --no-truth-frames -o "$tmp/seq"
# The RGB camera (cam1 of the simulator's camchain) as cam0 of a camchain.
awk '/^cam1:/ {f = 1; print "cam0:"; next} f && /^[^ ]/ {f = 0} f && !/T_cn_cnm1|rostopic|^    - \[/' \
  "$tmp/seq/calib.yaml" > "$tmp/rgb.yaml"
"$evortho" -q plan "$tmp/seq/rgb" --gnss "$tmp/seq/gnss.csv" --camera "$tmp/rgb.yaml" -o "$tmp/plan" \
  --parts 2 --overlap-m 15 --resolution 0.25 --tile-size 128 --slurm --part-cpus 1 \
  --part-mem-mb 1024 --tile-mem-mb 256 --tiles-per-task 8 --mosaic "$tmp/slurm.tif"
"$tmp/plan/slurm/submit.sh"
for _ in $(seq 600); do
  [ -z "$(squeue -h)" ] && break
  sleep 1
done
if [ -n "$(squeue -h)" ]; then
  echo "FAIL: jobs still queued after 600 s"; squeue; exit 1
fi
# 2 part tasks, balance, 2 tile tasks (16 tiles, 8 per task), finish.
completed=$(grep -c 'JobState=COMPLETED' "$tmp/slurm/jobcomp.txt" || true)
if [ "$completed" != 6 ] || grep -v 'JobState=COMPLETED' "$tmp/slurm/jobcomp.txt"; then
  echo "FAIL: expected 6 completed Slurm jobs, log:"; cat "$tmp/slurm/jobcomp.txt"
  tail -n 5 "$tmp"/plan/slurm/logs/*.log; exit 1
fi
for name in evortho-part evortho-balance evortho-tiles evortho-finish; do
  grep -q "Name=$name " "$tmp/slurm/jobcomp.txt" || { echo "FAIL: no $name job ran"; exit 1; }
done
[ -f "$tmp/slurm.tif" ] || { echo "FAIL: the finish job wrote no mosaic"; exit 1; }
# The local runner on the same plan (parts built: merge and finish again).
"$evortho" -q run-plan "$tmp/plan" -j 2 --mosaic "$tmp/local.tif" > /dev/null
cmp "$tmp/slurm.tif" "$tmp/local.tif" || { echo "FAIL: Slurm and local mosaics differ"; exit 1; }
# On the truth: median shift under 3 cells of 0.25 m.
"$evortho" -q eval "$tmp/slurm.tif" -r "$tmp/seq/truth/world.tif" --json "$tmp/eval.json" > /dev/null
python3 - "$tmp/eval.json" << 'EOF'
import json, sys
e = json.load(open(sys.argv[1]))
shift = e["local_shifts"]["median_m"]
print(f"slurm mosaic vs truth: median shift {shift:.3f} m, PSNR gray {e['metrics']['psnr_gray_db']:.2f} dB")
sys.exit(0 if shift < 0.75 else 1)
EOF
echo "OK: 6 Slurm jobs completed; mosaic identical to the local runner's"
