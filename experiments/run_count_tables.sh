#!/usr/bin/env bash
# The drop-in tables of the count-preserving default (issue #21), 2 CPU cores. Usage:
#   bash experiments/run_count_tables.sh [SEQ ...]      (default: kitti desk 7scenes)
# Per sequence, three `pixer-cv table` runs (5 seeds, USAC, every control; the controls draw
# from the same over-detected candidates as the default and return the same count):
#   matching       ORB, SIFT, BRISK, FAST, GFTT, ratio-test matching
#   klt            FAST, GFTT and the client's FAST25 (threshold 25 + NMS), KLT tracking,
#                  re-detect (replacing the tracks) below 1500, no forward-backward check
#   crosscheck300  the client's ORB_FT2 (1000 features, FAST threshold 2), cross-check
#                  matching keeping the 300 best matches (short_frames = frames with fewer)
# Indoor sequences use every 5th frame (the keyframe rule chosen on 7-Scenes by
# experiments/keyframe_step.py); KITTI every frame. A finished table is not run again.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1
declare -A DIR=([kitti]=../shared/data/kitti_00_first200 [desk]=../shared/data/vamr_checkerboard_desk
                [7scenes]=../shared/data/7scenes_redkitchen_1000)
declare -A STEP=([kitti]=1 [desk]=5 [7scenes]=5)
run() {
  local out=results/count_default/$1; shift
  [ -f "$out/table.csv" ] && return 0
  local t0=$SECONDS
  $PY -m pixer_cv table "$@" --seeds 5 --jobs 2 --quiet --estimator usac \
    --variants baseline,pixer,random,response,spread --out "$out" > /dev/null
  echo "$out: $((SECONDS - t0)) s" | tee -a results/count_default/timings.txt
}
mkdir -p results/count_default
for s in ${@:-kitti desk 7scenes}; do
  d=${DIR[$s]}; st=${STEP[$s]}
  run "${s}_matching" "$d" --frame-step "$st" --detectors ORB,SIFT,BRISK,FAST,GFTT
  run "${s}_klt" "$d" --frame-step "$st" --detectors FAST,GFTT,FAST25 --frontend klt
  run "${s}_crosscheck300" "$d" --frame-step "$st" --detectors ORB_FT2 --matcher crosscheck --best-n 300
done
