#!/usr/bin/env bash
# Issue #46 item 6: the two client patterns with wrap()'s default (results/client_patterns/DECLARED.md).
#   bash experiments/run_client_patterns.sh [SEQ ...]      (default: kitti desk 7scenes)
# Per sequence two `pixer-cv table` runs (5 seeds, plain RANSAC, baseline and default):
#   klt            FAST, GFTT and the client's FAST25, KLT tracking, re-detect below 1500
#   crosscheck300  the client's ORB_FT2, cross-check matching keeping the 300 best matches
# A finished table is not run again. Then: python experiments/client_patterns_report.py
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${OUT:-results/client_patterns}
export OMP_NUM_THREADS=1
D=../shared/data
[ -d "$D" ] || D=/work/shared/data
declare -A DIR=([kitti]=$D/kitti_00_first200 [desk]=$D/vamr_checkerboard_desk [7scenes]=$D/7scenes_redkitchen_1000)
declare -A STEP=([kitti]=1 [desk]=5 [7scenes]=5)
run() {
  local out=$OUT/$1; shift
  [ -f "$out/table.csv" ] && return 0
  local t0=$SECONDS
  $PY -m pixer_cv table "$@" --seeds 5 --jobs 2 --quiet --estimator ransac \
    --variants baseline,default --out "$out" > /dev/null
  echo "$out: $((SECONDS - t0)) s" | tee -a "$OUT/timings.txt"
}
mkdir -p "$OUT"
for s in ${@:-kitti desk 7scenes}; do
  d=${DIR[$s]}; st=${STEP[$s]}
  run "${s}_klt" "$d" --frame-step "$st" --detectors FAST,GFTT,FAST25 --frontend klt
  run "${s}_crosscheck300" "$d" --frame-step "$st" --detectors ORB_FT2 --matcher crosscheck --best-n 300
done
