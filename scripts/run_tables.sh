#!/usr/bin/env bash
# Reproduces the README's VO tables (2 CPU cores, ~35 min in all).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1
KITTI=${KITTI:-../shared/data/kitti_00_first200}
VAMR=${VAMR:-../shared/data/vamr_checkerboard_desk}
ALL=ORB,SIFT,BRISK,FAST,GFTT,SILK,XFEAT
HAND=ORB,SIFT,BRISK,FAST,GFTT
# Table I as in the paper: p_t = 0, sigma_t = 0.10 (KITTI setting), filter mode.
[ -f results/kitti_paper_sigma0.10/table.csv ] || $PY -m pixer_cv table "$KITTI" --detectors $ALL --seeds 3 --jobs 2 --quiet --out results/kitti_paper_sigma0.10
$PY -m pixer_cv table "$VAMR" --max-frames 300 --detectors $ALL --seeds 3 --jobs 2 --quiet --out results/vamr300_paper_sigma0.10
# Beyond the paper: drop the half of the keypoints with the lowest S = P*(1-U).
$PY -m pixer_cv table "$KITTI" --detectors $HAND --policy keypoint-keep:0.5 --seeds 3 --jobs 2 --quiet --out results/kitti_keypoint_keep0.5
$PY -m pixer_cv table "$VAMR" --max-frames 300 --detectors $HAND --policy keypoint-keep:0.5 --seeds 3 --jobs 2 --quiet --out results/vamr300_keypoint_keep0.5
