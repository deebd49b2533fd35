#!/usr/bin/env bash
# Issue #40 items 5-6: pose-quality of the declared candidates and controls at the client's count
# and at low budgets, with both estimators (results/pose_quality_budgets/DECLARED.md).
#   bash experiments/run_budgets.sh [SEQ ...]        (default: kitti06 kitti01 7scenes kitti desk)
# Environment (defaults in brackets):
#   BUDGETS     [full 150 300 600]  full = the registry's configuration (ORB/SIFT/GFTT 2000,
#               FAST threshold 20, BRISK); N = ORB/SIFT/GFTT configured for N keypoints and FAST
#               at the threshold giving about N on the training sequence of its kind
#   ESTIMATORS  [ransac usac]       FRAMES [all] (A:B: a smoke run on a few frames)
#   OUT         [results/pose_quality_budgets]    PY [.venv/bin/python]    JOBS [2]
# Pairs (declared): driving step 1, every frame; indoor by GT baseline (B below), every 5th frame.
# Each run: 3 seeds, the ratio-test matcher (the matching VO's); a finished run is not run again.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${OUT:-results/pose_quality_budgets}
JOBS=${JOBS:-2}
BUDGETS=${BUDGETS:-full 150 300 600}
ESTIMATORS=${ESTIMATORS:-ransac usac}
export OMP_NUM_THREADS=1
D=../shared/data
[ -d "$D" ] || D=/work/shared/data
declare -A DIR=([kitti06]=$D/kitti_06_first51 [kitti01]=$D/kitti_01_first51 [7scenes]=$D/7scenes_redkitchen_1000
                [kitti]=$D/kitti_00_first200 [desk]=$D/vamr_checkerboard_desk)
declare -A KIND=([kitti06]=driving [kitti01]=driving [kitti]=driving [7scenes]=indoor [desk]=indoor)
declare -A PAIRS=([kitti06]="--step 1 --stride 1" [kitti01]="--step 1 --stride 1" [kitti]="--step 1 --stride 1"
                  [7scenes]="--min-baseline ${B_7SCENES:-0.20} --stride 5" [desk]="--min-baseline ${B_DESK:-0.10} --stride 5")
# B: declared 0.10 m (7-Scenes) / 0.05 m (desk); the declared saturation guard fired on 7-Scenes
# (spread failed 58.0 % of cases with ransac at full count, > 50 %), so B doubled once for both
# (results/pose_quality_budgets/GUARD.md; the B = 0.10 runs are kept in guard_B0.10/).
declare -A TRAIN=([driving]=$D/kitti_06_first51 [indoor]=$D/7scenes_redkitchen_1000)  # FAST thresholds: training only
# issue #46's added no-learning candidate (DECLARED_46.md): cells of max(32, ⌊√(H·W/n)⌋) px
AUTOGRID32="autogrid32=spread:keep=1,pool=1.5,rank=response,cell=auto,min_cell=32"
# the declared candidates (all over-detect by 1.5 and return the bare count: the same candidates)
CANDS=(--candidate "S-ssc=spread:keep=1,pool=1.5,layout=ssc"
       --candidate "S-quadtree=spread:keep=1,pool=1.5,layout=quadtree"
       --candidate "S-autogrid=spread:keep=1,pool=1.5,cell=auto"
       --candidate "autogrid=spread:keep=1,pool=1.5,rank=response,cell=auto"
       --candidate "$AUTOGRID32")
CONTROLS=spread,random,ssc,quadtree
# SUPPLEMENT=1 (issue #46, DECLARED_46.md): only the added candidate beside the policy row and
# spread, in <cell>_autogrid32/, for the cells run before it was declared
if [ "${SUPPLEMENT:-0}" = "1" ]; then CANDS=(--candidate "$AUTOGRID32"); CONTROLS=spread; fi
mkdir -p "$OUT"

fast_threshold() {  # kind N -> threshold (cached in $OUT/fast_thresholds.txt)
  local cache=$OUT/fast_thresholds.txt
  touch "$cache"
  local t
  t=$(awk -v k="$1" -v n="$2" '$1 == k && $2 == n {print $3}' "$cache")
  if [ -z "$t" ]; then
    t=$($PY experiments/fast_threshold.py "${TRAIN[$1]}" "$2" --frames 20 | awk '{print $2}')
    echo "$1 $2 $t" >> "$cache"
  fi
  echo "$t"
}

detectors() {  # kind budget -> the --detectors list
  if [ "$2" = full ]; then echo ORB,SIFT,GFTT,FAST,BRISK; return; fi
  echo "ORB:nfeatures=$2,SIFT:nfeatures=$2,GFTT:nfeatures=$2,FAST:threshold=$(fast_threshold "$1" "$2")"
}

for name in ${@:-kitti06 kitti01 7scenes kitti desk}; do
  kind=${KIND[$name]}
  for budget in $BUDGETS; do
    dets=$(detectors "$kind" "$budget")
    for est in $ESTIMATORS; do
      out=$OUT/${name}_${budget}_${est}${SUPPLEMENT:+_autogrid32}
      [ "${SUPPLEMENT:-0}" = "1" ] || out=$OUT/${name}_${budget}_${est}
      [ -f "$out/pose_quality.json" ] && continue
      t0=$SECONDS
      # shellcheck disable=SC2086  # PAIRS holds several flags
      $PY -m pixer_cv pose-quality "${DIR[$name]}" ${PAIRS[$name]} ${FRAMES:+--frames "$FRAMES"} \
        --detectors "$dets" --seeds 3 --matcher ratio --estimator "$est" --controls "$CONTROLS" \
        --jobs "$JOBS" --quiet "${CANDS[@]}" --out "$out" > /dev/null
      echo "$out: $((SECONDS - t0)) s ($dets)" | tee -a "$OUT/timings.txt"
    done
  done
done
