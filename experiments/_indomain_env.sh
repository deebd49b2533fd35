# Shared settings of the in-domain experiments (sourced by indomain_finetune.sh and
# indomain_u_scale.sh): the venv's python, the shared data, the run and result folders, and
# the match-quality runs of one weight file under one policy on both shared sequences.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
D=../shared/data
OUT=${OUT:-runs/indomain}
R=results/indomain_finetune
mkdir -p $R

# mq NAME WEIGHTS POLICY: match-quality of WEIGHTS under POLICY on KITTI 00 and the desk,
# copied to $R/mq_NAME_<policy name>_{kitti,desk}.{md,json}
mq() {
  local name=$1 weights=$2 pol=$3 tag=${3%%:*}
  OMP_NUM_THREADS=1 $PY -m pixer_cv match-quality $D/kitti_00_first200 --min-baseline 0.5 --policy $pol \
      --weights "$weights" --jobs 2 --out $OUT/mq_${name}_${tag}_kitti > /dev/null
  OMP_NUM_THREADS=1 $PY -m pixer_cv match-quality $D/vamr_checkerboard_desk --min-baseline 0.02 --stride 2 \
      --policy $pol --weights "$weights" --jobs 2 --out $OUT/mq_${name}_${tag}_desk > /dev/null
  for q in kitti desk; do
    cp $OUT/mq_${name}_${tag}_$q/match_quality.md $R/mq_${name}_${tag}_$q.md
    cp $OUT/mq_${name}_${tag}_$q/match_quality.json $R/mq_${name}_${tag}_$q.json
  done
}

# stage3 NAME U_TARGET [ARGS...]: stage 3 anew on the in-domain stages 1-2, into ${OUT}_NAME
stage3() {
  local name=$1 u=$2; shift 2
  local o=${OUT}_$name
  rm -rf $o && mkdir -p $o && cp -r $OUT/stage1 $OUT/stage2 $o/
  OMP_NUM_THREADS=2 $PY -m pixer_cv train stage3 --data .data_mix --out $o --steps 600 --lr 1e-3 \
      --u-target $u "$@" --no-progress --force
  cp $o/stage3/run.json $R/stage3_$name.run.json
}
