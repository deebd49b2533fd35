#!/usr/bin/env bash
# Two-view pose quality of the declared candidates (results/pose_quality/DECLARED.md), issue #34.
#   bash experiments/run_pose_quality.sh [NAME ...]     (default: every run below)
# Each run: every pair (i, i+step), 3 seeds, USAC; the matcher of the VO rows it mirrors
# (matching rows: ratio test; the cross-check client: the 300 best cross-checked matches).
# KITTI: step 1; indoor: step 5, stride 5 (= consecutive frames of the tables' --frame-step 5).
# A finished run is not run again. Needs results/pose_quality/step1.pt (train_step_utility.py).
# Issue #40 made RANSAC the default estimator and added the ssc/quadtree controls: the flags
# below keep these runs as they were made (USAC; spread and random).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1
W=results/pose_quality/step1.pt
CANDS=(--candidate "auto-half=auto@scale=0.5"
       --candidate "S-cellveto=spread:keep=1,pool=1.5,rank=response,veto=0.2,veto_by=score,veto_in=cell"
       --candidate "step-rank=spread:keep=1,pool=1.5,rank=utility@$W"
       --candidate "step-cellveto=spread:keep=1,pool=1.5,rank=response,veto=0.2,veto_by=utility,veto_in=cell@$W")
declare -A DIR=([kitti]=../shared/data/kitti_00_first200 [desk]=../shared/data/vamr_checkerboard_desk
                [7scenes]=../shared/data/7scenes_redkitchen_1000 [kitti06]=../shared/data/kitti_06_first51
                [kitti01]=../shared/data/kitti_01_first51)
declare -A STEP=([kitti]=1 [desk]=5 [7scenes]=5 [kitti06]=1 [kitti01]=1)
run() {  # name seq detectors matcher-args...
  local out=results/pose_quality/$1 seq=$2 dets=$3; shift 3
  [ -f "$out/pose_quality.json" ] && return 0
  local t0=$SECONDS
  $PY -m pixer_cv pose-quality "${DIR[$seq]}" --step "${STEP[$seq]}" --stride "${STEP[$seq]}" \
    --detectors "$dets" --seeds 3 --jobs 2 --quiet --estimator usac --controls spread,random \
    "${CANDS[@]}" "$@" --out "$out" > /dev/null
  echo "$out: $((SECONDS - t0)) s" | tee -a results/pose_quality/timings.txt
}
# the paper's claim (issue #34 item 5): half the count — `pixer` = S-ranked half, `spread`/`random`
# at the same half, `bare` at its full count — with the learned ranking at half as a candidate
HALF=(--policy "spread:keep=0.5,pool=1.5"
      --candidate "step-rank-half=spread:keep=0.5,pool=1.5,rank=utility@$W"
      --candidate "step-cellveto-half=spread:keep=0.5,pool=1.5,rank=response,veto=0.2,veto_by=utility,veto_in=cell@$W")
half() {  # name seq
  local out=results/pose_quality/$1_half seq=$2
  [ -f "$out/pose_quality.json" ] && return 0
  local t0=$SECONDS
  $PY -m pixer_cv pose-quality "${DIR[$seq]}" --step "${STEP[$seq]}" --stride "${STEP[$seq]}" \
    --detectors ORB,SIFT,BRISK,FAST,GFTT --seeds 3 --jobs 2 --quiet --estimator usac --controls spread,random \
    --matcher ratio "${HALF[@]}" --out "$out" > /dev/null
  echo "$out: $((SECONDS - t0)) s" | tee -a results/pose_quality/timings.txt
}
for name in ${@:-kitti06 kitti01 7scenes kitti desk}; do
  run "${name}_ratio" "$name" ORB,SIFT,BRISK,FAST,GFTT --matcher ratio
  run "${name}_cc300" "$name" ORB_FT2 --matcher crosscheck --best-n 300
done
for name in ${HALF_RUNS:-kitti desk}; do
  half "$name" "$name"
done
