#!/usr/bin/env bash
# Reproduces the README's VO tables (2 CPU cores; ~13 + ~13 + ~6 min).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1
KITTI=${KITTI:-../shared/data/kitti_00_first200}
VAMR=${VAMR:-../shared/data/vamr_checkerboard_desk}
ALL=ORB,SIFT,BRISK,FAST,GFTT,SILK,XFEAT
HAND=ORB,SIFT,BRISK,FAST,GFTT
run() { local out=$1; shift; [ -f "$out/table.csv" ] || $PY -m pixer_cv table "$@" --seeds 3 --jobs 2 --quiet --out "$out"; }
# PIXER with a keypoint budget: drop the half of each frame's keypoints with the lowest
# S = P*(1-U) (keep ratio fixed a priori at the paper's ~50 % reduction, not tuned).
run results/kitti_keypoint_keep0.5 "$KITTI" --detectors $ALL --policy keypoint-keep:0.5
run results/vamr300_keypoint_keep0.5 "$VAMR" --max-frames 300 --detectors $HAND --policy keypoint-keep:0.5
# The paper's fixed thresholds p_t = 0, sigma_t = 0.10 (KITTI setting) with the shipped U scale.
run results/kitti_paper_sigma0.10 "$KITTI" --detectors $ALL
