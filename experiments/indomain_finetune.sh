#!/usr/bin/env bash
# Question (featureness-model issue, items 1, 3 and 5): does training on in-domain driving
# frames, and a U that does not simply follow P, make PIXER's S rank keypoints better than the
# detector's response (the `spread` control), and give the paper's sigma_t = 0.10 its meaning?
# Data mix (documented; symlinks in the git-ignored .data_mix/): the 680 train_images photos,
# the 199 nuScenes driving frames, frames 0-45 of kitti_06_first51 and of kitti_01_first51
# (frames 46-50 of each are kept apart for validation, never trained on).
# Training: fine-tune the shipped lite weights (stage 1 --init, 2000 steps, lr 1e-3), stage 2 anew
# (600 steps), then stage 3 (600 steps, lr 1e-3) once per U target: variance (as shipped),
# relative-variance, logit-variance.
# Measures, per candidate (shipped + the three): keep fraction of ORB-2000 keypoints at
# p_t = 0, sigma_t = 0.10 on the 10 held-out KITTI 06/01 frames; `pixer-cv match-quality` on
# kitti_00_first200 and the desk under the default policy (and budget:1000 for two of them; veto-spread for the shipped one).
#   bash experiments/indomain_finetune.sh          (~50 min on 2 cores; output results/indomain_finetune/)
source "$(dirname "$0")/_indomain_env.sh"
MIX=.data_mix
rm -rf $MIX $MIX.val && mkdir -p $MIX/photos $MIX/nuscenes $MIX/kitti06 $MIX/kitti01 $MIX.val
for f in $D/train_images/*.jpg $D/train_images/*.png; do [ -e "$f" ] && ln -s "$(realpath "$f")" $MIX/photos/; done
for f in $D/train_driving_nuscenes/*.jpg $D/train_driving_nuscenes/*.png; do [ -e "$f" ] && ln -s "$(realpath "$f")" $MIX/nuscenes/; done
for s in 06 01; do
  for i in $(seq 0 45); do ln -s "$(realpath $D/kitti_${s}_first51/images/$(printf %06d $i).png)" $MIX/kitti$s/; done
  for i in $(seq 46 50); do ln -s "$(realpath $D/kitti_${s}_first51/images/$(printf %06d $i).png)" $MIX.val/k${s}_$i.png; done
done
echo "mix: $(find $MIX -type l | wc -l) training images, $(find $MIX.val -type l | wc -l) held out" | tee $R/run.txt
W=$($PY -c "from pixer_cv.runtime.weights import pretrained_path; print(pretrained_path('default')[0])")
t0=$SECONDS
OMP_NUM_THREADS=2 $PY -m pixer_cv train stage1 --data $MIX --out $OUT --init "$W" --steps 2000 --lr 1e-3 --no-progress --force
OMP_NUM_THREADS=2 $PY -m pixer_cv train stage2 --data $MIX --out $OUT --steps 600 --no-progress --force
echo "stages 1-2: $((SECONDS - t0)) s" | tee -a $R/run.txt
for u in variance relative-variance logit-variance; do stage3 $u $u; done
for s in 1 2; do cp $OUT/stage$s/run.json $R/stage$s.run.json; done
echo "training: $((SECONDS - t0)) s" | tee -a $R/run.txt
OMP_NUM_THREADS=1 $PY experiments/sigma_keep.py "$W" ${OUT}_variance ${OUT}_relative-variance ${OUT}_logit-variance \
    | tee $R/sigma_keep.md
for w in shipped variance relative-variance logit-variance; do
  WF="$W"; [ $w != shipped ] && WF=${OUT}_$w/pixer_weights.pt
  mq $w "$WF" spread:0.5,pool=1
  { [ $w = shipped ] || [ $w = variance ]; } && mq $w "$WF" spread:1000,pool=1
done
mq shipped "$W" spread:keep=0.5,pool=1,rank=response,veto=0.2
echo "total: $((SECONDS - t0)) s" | tee -a $R/run.txt
