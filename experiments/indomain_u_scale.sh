#!/usr/bin/env bash
# Follow-up of indomain_finetune.sh (run it first): the U scale that gives the paper's
# sigma_t = 0.10 its meaning. Stage 3 anew on the same in-domain stages 1-2 with
# --u-at-median 0.10 — v_ref chosen on the training crops so that U = 0.10 at the median cell,
# over all cells (`*_median`) or over the featureful ones, P in its top quartile, where keypoints
# are (`*_featureful`) — for the variance and logit-variance targets. Measures the keep fraction
# at p_t = 0, sigma_t = 0.10 on the held-out KITTI 06/01 frames (the choice) and on KITTI 00
# (reported only), match-quality of the `*_median` models under the default policy, and the
# Table I rows of the featureful variance model at the paper's thresholds on KITTI 00.
#   bash experiments/indomain_u_scale.sh     (~35 min; output results/indomain_finetune/)
source "$(dirname "$0")/_indomain_env.sh"
for u in variance logit-variance; do
  stage3 ${u}_median $u --u-at-median 0.10
  stage3 ${u}_featureful $u --u-at-median 0.10 --u-median-over featureful
done
export OMP_NUM_THREADS=1
$PY experiments/sigma_keep.py ${OUT}_variance_median ${OUT}_logit-variance_median --kitti00 \
    | tee $R/sigma_keep_median.md
$PY experiments/sigma_keep.py ${OUT}_variance_featureful ${OUT}_logit-variance_featureful --kitti00 \
    --title "candidate (U = 0.10 at the median featureful training cell)" | tee $R/sigma_keep_featureful.md
for w in variance_median logit-variance_median; do mq $w ${OUT}_$w/pixer_weights.pt spread:0.5,pool=1; done
$PY -m pixer_cv table $D/kitti_00_first200 --detectors ORB,SIFT,BRISK,FAST,GFTT \
    --weights ${OUT}_variance_featureful/pixer_weights.pt --p-t 0 --sigma-t 0.10 --estimator usac \
    --seeds 5 --jobs 2 --variants baseline,pixer --quiet --out $R/table_sigma010_kitti
