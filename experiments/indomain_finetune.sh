#!/usr/bin/env bash
# Question (featureness-model issue, items 1 and 5): does training on in-domain driving frames
# make S rank keypoints better than the detector's response (the `spread` control)?
# Data mix (documented, built as symlinks in the git-ignored .data_mix/): the 680 train_images
# photos, the 199 nuScenes driving frames, and frames 0-45 of kitti_06_first51 and
# kitti_01_first51 (frames 46-50 of each are kept apart, never trained on). Fine-tunes the
# shipped lite weights (stage 1 --init, 2000 steps, lr 1e-3; stages 2 and 3 anew, 600 steps
# each), then measures shipped vs fine-tuned with `pixer-cv match-quality` on kitti_00_first200
# and the desk sequence, under the default policy and under budget:1000.
#   bash experiments/indomain_finetune.sh          (~35 min on 2 cores; output results/indomain_finetune/)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
D=../shared/data
OUT=${OUT:-runs/indomain}
R=results/indomain_finetune
MIX=.data_mix
rm -rf $MIX && mkdir -p $MIX/photos $MIX/nuscenes $MIX/kitti06 $MIX/kitti01
for f in $D/train_images/*.jpg $D/train_images/*.png; do [ -e "$f" ] && ln -s "$(realpath "$f")" $MIX/photos/; done
for f in $D/train_driving_nuscenes/*.jpg $D/train_driving_nuscenes/*.png; do [ -e "$f" ] && ln -s "$(realpath "$f")" $MIX/nuscenes/; done
for s in 06 01; do
  for i in $(seq 0 45); do ln -s "$(realpath $D/kitti_${s}_first51/images/$(printf %06d $i).png)" $MIX/kitti$s/; done
done
echo "mix: $(find $MIX -type l | wc -l) images" | tee /tmp/indomain_mix.txt
W=$($PY -c "from pixer_cv.runtime.weights import pretrained_path; print(pretrained_path('default')[0])")
export OMP_NUM_THREADS=2
t0=$SECONDS
$PY -m pixer_cv train stage1 --data $MIX --out $OUT --init "$W" --steps 2000 --lr 1e-3 --no-progress --force
$PY -m pixer_cv train stage2 --data $MIX --out $OUT --steps 600 --no-progress --force
$PY -m pixer_cv train stage3 --data $MIX --out $OUT --steps 600 --lr 1e-3 --no-progress --force
echo "training: $((SECONDS - t0)) s" | tee -a /tmp/indomain_mix.txt
export OMP_NUM_THREADS=1
mkdir -p $R
cp /tmp/indomain_mix.txt $R/run.txt
for s in 1 2 3; do cp $OUT/stage$s/run.json $R/stage$s.run.json; done
for w in shipped indomain; do
  WF="$W"; [ $w = indomain ] && WF=$OUT/pixer_weights.pt
  for pol in spread-keep:0.5 budget:1000; do
    tag=${pol%%:*}
    $PY -m pixer_cv match-quality $D/kitti_00_first200 --min-baseline 0.5 --policy $pol --weights "$WF" --jobs 2 --out $OUT/mq_${w}_${tag}_kitti > /dev/null
    $PY -m pixer_cv match-quality $D/vamr_checkerboard_desk --min-baseline 0.02 --stride 2 --policy $pol --weights "$WF" --jobs 2 --out $OUT/mq_${w}_${tag}_desk > /dev/null
    for q in kitti desk; do cp $OUT/mq_${w}_${tag}_$q/match_quality.md $R/mq_${w}_${tag}_$q.md; cp $OUT/mq_${w}_${tag}_$q/match_quality.json $R/mq_${w}_${tag}_$q.json; done
  done
done
echo "total: $((SECONDS - t0)) s" | tee -a $R/run.txt
