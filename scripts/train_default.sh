#!/usr/bin/env bash
# Reproduces the shipped default weights (lite preset) on ../shared/data/train_images, 2 CPU cores.
# Each stage is capped by wall time; rerun with RESUME=--resume to continue an interrupted run.
set -euo pipefail
DATA=${DATA:-../shared/data/train_images}
OUT=${OUT:-runs/default}
PY=${PY:-python}
RESUME=${RESUME:-}
$PY -m pixer_cv train stage1 --data "$DATA" --out "$OUT" --steps 20000 --max-minutes ${S1_MIN:-30} --no-progress $RESUME
$PY -m pixer_cv train stage2 --data "$DATA" --out "$OUT" --steps 20000 --max-minutes ${S2_MIN:-10} --no-progress $RESUME
$PY -m pixer_cv train stage3 --data "$DATA" --out "$OUT" --steps 20000 --max-minutes ${S3_MIN:-10} --no-progress $RESUME
