#!/usr/bin/env bash
# Follow-up of indomain_finetune.sh (run it first): the U scale that gives the paper's
# sigma_t = 0.10 its meaning. Stage 3 anew on the same in-domain stages 1-2, with
# --u-at-median 0.10 (v_ref chosen on the training crops so that U = 0.10 at the median cell,
# i.e. sigma_t = 0.10 keeps the more certain half of the training images' area), for the
# variance and logit-variance targets. Measures the keep fraction at p_t = 0, sigma_t = 0.10 on
# the held-out KITTI 06/01 frames (the choice) and on KITTI 00 frames 0-199 (reported only),
# and match-quality on both shared sequences under the default policy.
#   bash experiments/indomain_u_scale.sh     (~20 min; output results/indomain_finetune/)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
D=../shared/data
OUT=${OUT:-runs/indomain}
R=results/indomain_finetune
export OMP_NUM_THREADS=2
for u in variance logit-variance; do
  O=${OUT}_${u}_median; rm -rf $O; mkdir -p $O; cp -r $OUT/stage1 $OUT/stage2 $O/
  $PY -m pixer_cv train stage3 --data .data_mix --out $O --steps 600 --lr 1e-3 --u-target $u \
      --u-at-median 0.10 --no-progress --force
  cp $O/stage3/run.json $R/stage3_${u}_median.run.json
done
export OMP_NUM_THREADS=1
$PY - ${OUT}_variance_median ${OUT}_logit-variance_median > $R/sigma_keep_median.md <<'PYEOF'
import sys, glob, cv2, numpy as np, pixer_cv
sets = {"held-out KITTI 06/01 (10 frames)": sorted(glob.glob(".data_mix.val/*.png")),
        "KITTI 00 frames 0-199 (every 10th; report only)": sorted(glob.glob("../shared/data/kitti_00_first200/images/*.png"))[::10]}
print("| candidate | " + " | ".join(f"ORB-2000 kept at p_t = 0, sigma_t = 0.10: {k}" for k in sets) + " |")
print("|---|" + "---|" * len(sets))
for arg in sys.argv[1:]:
    model = pixer_cv.Pixer.load(arg + "/pixer_weights.pt")
    cells = []
    for paths in sets.values():
        kept = total = 0
        for p in paths:
            f = cv2.imread(p, 0)
            total += len(cv2.ORB_create(2000).detect(f))
            kept += len(pixer_cv.wrap(cv2.ORB_create(2000), model=model, p_t=0.0, sigma_t=0.10).detect(f))
        cells.append(f"{100 * kept / total:.1f} %")
    print(f"| {arg.split('_', 1)[1]} | " + " | ".join(cells) + " |")
PYEOF
cat $R/sigma_keep_median.md
for w in variance_median logit-variance_median; do
  WF=${OUT}_$w/pixer_weights.pt
  $PY -m pixer_cv match-quality $D/kitti_00_first200 --min-baseline 0.5 --policy spread-keep:0.5 --weights "$WF" --jobs 2 --out $OUT/mq_${w}_spread-keep_kitti > /dev/null
  $PY -m pixer_cv match-quality $D/vamr_checkerboard_desk --min-baseline 0.02 --stride 2 --policy spread-keep:0.5 --weights "$WF" --jobs 2 --out $OUT/mq_${w}_spread-keep_desk > /dev/null
  for q in kitti desk; do cp $OUT/mq_${w}_spread-keep_$q/match_quality.md $R/mq_${w}_spread-keep_$q.md; cp $OUT/mq_${w}_spread-keep_$q/match_quality.json $R/mq_${w}_spread-keep_$q.json; done
done
# featureful variant (the median over cells with P in its top quartile, where keypoints are),
# and Table I rows of its variance model at the paper's thresholds on KITTI 00:
#   O=runs/indomain_variance_featureful; cp -r runs/indomain/stage{1,2} $O/
#   .venv/bin/python -m pixer_cv train stage3 --data .data_mix --out $O --steps 600 --lr 1e-3 \
#       --u-target variance --u-at-median 0.10 --u-median-over featureful --force
#   (the same with --u-target logit-variance), keep fractions -> results/indomain_finetune/sigma_keep_featureful.md
#   .venv/bin/pixer-cv table ../shared/data/kitti_00_first200 --detectors ORB,SIFT,BRISK,FAST,GFTT \
#       --weights $O/pixer_weights.pt --p-t 0 --sigma-t 0.10 --estimator usac --seeds 5 --jobs 2 \
#       --variants baseline,pixer --out results/indomain_finetune/table_sigma010_kitti
