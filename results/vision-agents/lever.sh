#!/bin/bash
# A lever on the image models: train.sh's training with extra finetune flags, under a name.
#   bash results/vision-agents/lever.sh CLIPMOTION TASK NAME "KINDS" FLAG...
# e.g. nobalance "motion zsrm" --no-balance       (uniform instead of class-balanced sampling)
#      reversed  motion --reversed-pairs          (also every pair played backwards)

# Checkpoints: models/agents-NAME/TASK/; logs and eval-model metrics:
# results/vision-agents/TASK/NAME-<model>-{train.log,eval/}.
set -euo pipefail
CM=$1 TASK=$2 NAME=$3 KINDS=$4; shift 4
mkdir -p "models/agents-$NAME/$TASK" "results/vision-agents/$TASK"
for kind in $KINDS; do
  cmd=finetune; model=motion-image; [ "$kind" = zsrm ] && cmd=finetune-zsrm && model=zsrm
  ckpt="models/agents-$NAME/$TASK/$model.safetensors"
  $CM $cmd --task "$TASK" --data "datasets/agents/$TASK" --out "$ckpt" --config small --pretrained none \
    --epochs 6 --batch-size 64 --precision bf16 --threads 1 --no-progress "$@" \
    2>&1 | tee "results/vision-agents/$TASK/$NAME-$model-train.log"
  $CM eval-model --model "$ckpt" --data "datasets/agents/$TASK" --agent-data "datasets/agents-heldout/$TASK" \
    --out-dir "results/vision-agents/$TASK/$NAME-$model-eval"
done
