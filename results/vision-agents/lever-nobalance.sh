#!/bin/bash
# Lever: uniform instead of class-balanced sampling (finetune --no-balance), pick-place,
# otherwise as train.sh. Balanced sampling trains for a uniform class prior; agent
# episodes are ~74% unwanted, so a balanced model over-predicts the later motions.
set -euo pipefail
CM=${1:-clipmotion} TASK=${2:-pick-place-v3}
mkdir -p "models/agents-nobalance/$TASK"
for kind in motion zsrm; do
  cmd=finetune; name=motion-image; [ $kind = zsrm ] && cmd=finetune-zsrm && name=zsrm
  $CM $cmd --task "$TASK" --data "datasets/agents/$TASK" --out "models/agents-nobalance/$TASK/$name.safetensors" \
    --config small --pretrained none --epochs 6 --batch-size 64 --precision bf16 --threads 1 --no-progress --no-balance \
    2>&1 | tee "results/vision-agents/$TASK/nobalance-$name-train.log"
  $CM eval-model --model "models/agents-nobalance/$TASK/$name.safetensors" --data "datasets/agents/$TASK" \
    --agent-data "datasets/agents-heldout/$TASK" --out-dir "results/vision-agents/$TASK/nobalance-$name-eval"
done
