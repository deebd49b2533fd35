#!/usr/bin/env bash
# Experiment: does more stage-1 training change how PIXER's S ranks keypoints?
# Fine-tunes the shipped weights (stage 1: +38 min, then stages 2 and 3 anew, 10 min each; ~60 min
# on 2 cores), then compares the result with the shipped .pt (both on the torch backend):
# validation on held-out pairs and `pixer-cv match-quality` on both shared sequences.
# Results of the run in the README: results/finetune_experiment/.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=2
PY=.venv/bin/python
OUT=${OUT:-runs/finetune}
DATA=../shared/data/train_images
W=$($PY -c "from pixer_cv.runtime.weights import pretrained_path; print(pretrained_path('default')[0])")
date
$PY -m pixer_cv train stage1 --data $DATA --out $OUT --init "$W" --steps 20000 --lr 1e-3 --max-minutes 38 --no-progress
date
$PY -m pixer_cv train stage2 --data $DATA --out $OUT --steps 20000 --max-minutes 10 --no-progress
date
$PY -m pixer_cv train stage3 --data $DATA --out $OUT --steps 20000 --lr 1e-3 --max-minutes 10 --no-progress
date
export OMP_NUM_THREADS=1
KITTI=${KITTI:-../shared/data/kitti_00_first200}
VAMR=${VAMR:-../shared/data/vamr_checkerboard_desk}
R=results/finetune_experiment
mkdir -p $R
$PY -m pixer_cv validate --weights $OUT/pixer_weights.pt --run $OUT --data $DATA --pairs 40 --json $R/validation_finetune.json > /dev/null
$PY -m pixer_cv validate --weights "$W" --data $DATA --pairs 40 --json $R/validation_shipped.json > /dev/null
for w in shipped finetune; do
  WF="$W"; [ $w = finetune ] && WF=$OUT/pixer_weights.pt
  $PY -m pixer_cv match-quality "$KITTI" --min-baseline 0.5 --weights "$WF" --out $OUT/mq_${w}_kitti > /dev/null
  $PY -m pixer_cv match-quality "$VAMR" --min-baseline 0.02 --stride 2 --weights "$WF" --out $OUT/mq_${w}_desk > /dev/null
  for s in kitti desk; do
    cp $OUT/mq_${w}_$s/match_quality.md $R/mq_${w}_$s.md; cp $OUT/mq_${w}_$s/match_quality.json $R/mq_${w}_$s.json
  done
done
for s in 1 2 3; do cp $OUT/stage$s/run.json $R/stage$s.run.json; done
echo DONE
