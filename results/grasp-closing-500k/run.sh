#!/usr/bin/env bash
# motion-progress with grasp_closing=false (issue 12: the grasp stage's psi is the gripper's
# closeness alone, closing pays nothing by itself) on pick-place, with the 500K grid's agent
# (results/grid-500k: hidden 128, 25 updates per 100-step episode, n-step 3, 5K warm-up, std
# 0.5 -> 0.1 over 100K samples, the newest 100K transitions, evaluation every 10K samples with
# 10 episodes at the 500-step horizon), seed by seed against that grid's plain motion-progress
# and default pick-place trials (copied into baseline/runs by summarize.sh). A trial that exists
# here with its checkpoints is continued to STEPS (an extended run equals an uninterrupted one,
# tests/test_train_resume.py), so the budget can grow session by session; else it starts from
# nothing. Each finished trial's config.json + metrics.csv is committed at once.
# Usage: results/grasp-closing-500k/run.sh TASK SEED [STEPS]
set -eu
TASK=$1; SEED=$2; STEPS=${3:-500000}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
RUN=results/grasp-closing-500k/runs/$TASK/motion-progress/seed$SEED
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
cd "$ROOT"
if [ -f "$RUN/checkpoints/latest" ]; then
  "$CM" train --resume "$RUN" --steps "$STEPS" --no-progress
else
  "$CM" train --task "$TASK" --reward motion-progress --reward-option grasp_closing=false --steps "$STEPS" \
    --seed "$SEED" --eval-every 10000 --eval-episodes 10 --updates-per-episode 25 --warmup 5000 \
    --buffer-size 100000 --agent hidden_dim=128 --agent std_decay_samples=100000 --agent n_step=3 \
    --out "$RUN" --no-progress
fi
flock /tmp/clipmotion-grid-500k.lock results/commit-trial.sh \
  "results/grasp-closing-500k: $TASK motion-progress grasp_closing=false seed $SEED at $STEPS samples" "$RUN"
