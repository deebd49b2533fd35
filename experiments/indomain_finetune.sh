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
# kitti_00_first200 and the desk under the default policy (and budget:1000 for two of them).
#   bash experiments/indomain_finetune.sh          (~50 min on 2 cores; output results/indomain_finetune/)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
D=../shared/data
OUT=${OUT:-runs/indomain}
R=results/indomain_finetune
MIX=.data_mix
rm -rf $MIX && mkdir -p $MIX/photos $MIX/nuscenes $MIX/kitti06 $MIX/kitti01 $MIX.val
for f in $D/train_images/*.jpg $D/train_images/*.png; do [ -e "$f" ] && ln -s "$(realpath "$f")" $MIX/photos/; done
for f in $D/train_driving_nuscenes/*.jpg $D/train_driving_nuscenes/*.png; do [ -e "$f" ] && ln -s "$(realpath "$f")" $MIX/nuscenes/; done
for s in 06 01; do
  for i in $(seq 0 45); do ln -s "$(realpath $D/kitti_${s}_first51/images/$(printf %06d $i).png)" $MIX/kitti$s/; done
  for i in $(seq 46 50); do ln -s "$(realpath $D/kitti_${s}_first51/images/$(printf %06d $i).png)" $MIX.val/k${s}_$i.png; done
done
mkdir -p $R
echo "mix: $(find $MIX -type l | wc -l) training images, $(find $MIX.val -type l | wc -l) held out" | tee $R/run.txt
W=$($PY -c "from pixer_cv.runtime.weights import pretrained_path; print(pretrained_path('default')[0])")
export OMP_NUM_THREADS=2
t0=$SECONDS
$PY -m pixer_cv train stage1 --data $MIX --out $OUT --init "$W" --steps 2000 --lr 1e-3 --no-progress --force
$PY -m pixer_cv train stage2 --data $MIX --out $OUT --steps 600 --no-progress --force
echo "stages 1-2: $((SECONDS - t0)) s" | tee -a $R/run.txt
for u in variance relative-variance logit-variance; do
  O=${OUT}_$u; rm -rf $O; mkdir -p $O; cp -r $OUT/stage1 $OUT/stage2 $O/
  $PY -m pixer_cv train stage3 --data $MIX --out $O --steps 600 --lr 1e-3 --u-target $u --no-progress --force
  cp $O/stage3/run.json $R/stage3_$u.run.json
done
for s in 1 2; do cp $OUT/stage$s/run.json $R/stage$s.run.json; done
echo "training: $((SECONDS - t0)) s" | tee -a $R/run.txt
export OMP_NUM_THREADS=1
# keep fraction at the paper's thresholds on the held-out in-domain frames
$PY - "$W" ${OUT}_variance ${OUT}_relative-variance ${OUT}_logit-variance > $R/sigma_keep.md <<'PYEOF'
import sys, glob, cv2, numpy as np, pixer_cv
frames = [cv2.imread(p, 0) for p in sorted(glob.glob(".data_mix.val/*.png"))]
print("| candidate | ORB-2000 keypoints kept at p_t = 0, sigma_t = 0.10 (10 held-out KITTI 06/01 frames) | median U at the keypoints |")
print("|---|---|---|")
for arg in sys.argv[1:]:
    model = pixer_cv.Pixer.load(arg if arg.endswith(".pt") else arg + "/pixer_weights.pt")
    kept = total = 0
    us = []
    for f in frames:
        kps = cv2.ORB_create(2000).detect(f)
        w = pixer_cv.wrap(cv2.ORB_create(2000), model=model, p_t=0.0, sigma_t=0.10)
        kept += len(w.detect(f)); total += len(kps)
        us.append(w.keypoint_featureness(kps, w.pixer.featureness(f))[1])
    name = "shipped" if arg.endswith(".pt") else arg.split("_", 1)[1]
    print(f"| {name} | {100 * kept / total:.1f} % | {float(np.median(np.concatenate(us))):.3f} |")
PYEOF
cat $R/sigma_keep.md
for w in shipped variance relative-variance logit-variance; do
  WF="$W"; [ $w != shipped ] && WF=${OUT}_$w/pixer_weights.pt
  pols="spread-keep:0.5"; { [ $w = shipped ] || [ $w = variance ]; } && pols="spread-keep:0.5 budget:1000"
  for pol in $pols; do
    tag=${pol%%:*}
    $PY -m pixer_cv match-quality $D/kitti_00_first200 --min-baseline 0.5 --policy $pol --weights "$WF" --jobs 2 --out $OUT/mq_${w}_${tag}_kitti > /dev/null
    $PY -m pixer_cv match-quality $D/vamr_checkerboard_desk --min-baseline 0.02 --stride 2 --policy $pol --weights "$WF" --jobs 2 --out $OUT/mq_${w}_${tag}_desk > /dev/null
    for q in kitti desk; do cp $OUT/mq_${w}_${tag}_$q/match_quality.md $R/mq_${w}_${tag}_$q.md; cp $OUT/mq_${w}_${tag}_$q/match_quality.json $R/mq_${w}_${tag}_$q.json; done
  done
done
echo "total: $((SECONDS - t0)) s" | tee -a $R/run.txt
