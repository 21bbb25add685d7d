#!/bin/bash
# One motion-image-progress trial with goal_reward=0: results/image-100k/run.sh's ARM=potential-next
# (the image stage one stage at a time, the one-frame image potential, min_confidence from the
# model's validation split, the reward measured on the agent's transitions every 10K samples, the
# agent of results/progress-100k) with the per-step pay for the model's goal calls turned off, so
# the reward is the stage progress and the image potential alone: Phi(o', k') - Phi(o, k).
# STEPS (default 60000) and EVAL_EVERY (default 20000) as in results/image-potential-next.
# The finished trial's config.json, metrics.csv and refresh.csv are committed.
#
# Usage: bash results/image-goal0/run.sh CLIPMOTION TASK [SEED]
set -euo pipefail
CM=$1 TASK=$2 SEED=${3:-0}
P=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["min_confidence"]["value"])' \
  "results/vision-agents/$TASK/confident-motion-image-eval/metrics.json")
STEPS=${STEPS:-60000}
OUT=results/image-goal0/runs/$TASK/motion-image-progress/seed$SEED
start=$(date +%s)
$CM train --task "$TASK" --reward motion-image-progress \
  --reward-option "model=models/agents/$TASK/motion-image.safetensors" \
  --reward-option "potential=models/agents/$TASK/potential.safetensors" \
  --reward-option min_confidence=$P --reward-option advance=next --reward-option goal_reward=0 \
  --reward-option refresh_every=10000 --reward-option refresh_steps=0 \
  --steps "$STEPS" --seed "$SEED" --eval-every "${EVAL_EVERY:-20000}" --eval-episodes 10 \
  --updates-per-episode 25 --warmup 5000 \
  --agent hidden_dim=128 --agent std_decay_samples=100000 --agent n_step=3 --out "$OUT" --no-progress
echo "$TASK motion-image-progress goal_reward=0 seed$SEED $(( $(date +%s) - start )) s" >> results/image-goal0/wall-times.txt
flock /tmp/clipmotion-grid-500k.lock bash results/commit-trial.sh \
  "results/image-goal0: $TASK motion-image-progress goal_reward=0 seed $SEED ($STEPS samples)" "$OUT" results/image-goal0/wall-times.txt
