#!/bin/bash
# The one-frame image potential psi-hat of each task (clipmotion.vision.potential), trained on the
# same real-agent dataset as the task's motion model (datasets/agents/<task>, collect.sh) and checked
# on the held-out agents (datasets/agents-heldout/<task>): `small` image tower, 64 px corner2,
# RANDOMLY INITIALISED (no pretrained weights can be downloaded here), 6 epochs over the ~18K frames
# of the 90/10 episode split, fp32, 1 thread. Targets: motion-progress's psi_k of every frame's state
# at every stage k (its default options). The checkpoint goes to models/agents/<task>/potential.safetensors
# (ignored: rerun to rebuild), its metrics (psi-hat against psi; the shaping reward it pays against the
# state reward's on the same transitions) to results/vision-agents/<task>/potential-metrics.json
# (committed), the log to results/vision-agents/<task>/potential-train.log.
# PAIR_WEIGHT=w (w > 0) trains it with the step term (`train-potential --pair-weight w`: batches of
# consecutive frame pairs whose psi-hat differences are fitted to psi's) as potential-pairs in place
# of potential (checkpoint, metrics and log), which run.sh's -pairs arms read.
#
# Usage: [PAIR_WEIGHT=w] bash results/vision-agents/potential.sh [CLIPMOTION] [TASK...]
set -euo pipefail
CM=${1:-clipmotion}; shift || true
TASKS=${*:-pick-place-v3 drawer-open-v3 plate-slide-side-v3 push-back-v3 button-press-v3 window-close-v3}
NAME=potential PAIRS=()
if [ "${PAIR_WEIGHT:-0}" != 0 ]; then NAME=potential-pairs PAIRS=(--pair-weight "$PAIR_WEIGHT"); fi
for task in $TASKS; do
  mkdir -p "models/agents/$task" "results/vision-agents/$task"
  ckpt="models/agents/$task/$NAME.safetensors"
  echo "== $task $NAME"
  $CM train-potential --task "$task" --data "datasets/agents/$task" --heldout "datasets/agents-heldout/$task" \
    --out "$ckpt" --config small --pretrained none --epochs 6 --batch-size 64 --threads 1 --no-progress \
    "${PAIRS[@]}" 2>&1 | tee "results/vision-agents/$task/$NAME-train.log"
  cp "models/agents/$task/$NAME-metrics.json" "results/vision-agents/$task/$NAME-metrics.json"
done
