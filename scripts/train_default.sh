#!/usr/bin/env bash
# Reproduces the shipped default weights (lite preset) on ../shared/data/train_images, 2 CPU cores.
# Each stage is capped by wall time; rerun with RESUME=--resume to continue an interrupted run.
# Deviation from the paper's schedule, for the CPU budget: stage 1 and 3 use Adam lr 1e-3
# (the CLI default is SiLK's 1e-4, meant for ~100k-step GPU runs).
set -euo pipefail
DATA=${DATA:-../shared/data/train_images}
OUT=${OUT:-runs/default}
PY=${PY:-python}
RESUME=${RESUME:-}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
$PY -m pixer_cv train stage1 --data "$DATA" --out "$OUT" --steps 20000 --lr 1e-3 --max-minutes ${S1_MIN:-35} --no-progress $RESUME
$PY -m pixer_cv train stage2 --data "$DATA" --out "$OUT" --steps 20000 --max-minutes ${S2_MIN:-12} --no-progress $RESUME
$PY -m pixer_cv train stage3 --data "$DATA" --out "$OUT" --steps 20000 --lr 1e-3 --max-minutes ${S3_MIN:-12} --no-progress $RESUME
