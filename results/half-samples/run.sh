#!/usr/bin/env bash
# Issue 12's "≤ ½ the default's samples to 80%" criterion, measured finely: the 500K grid's agent and
# seeds (results/grid-500k: hidden 128, 25 updates per 100-step episode, n-step 3, 5K warm-up of
# random actions, std 0.5 -> 0.1 over 100K samples, the newest 100K transitions, 10 evaluation
# episodes at the 500-step horizon) on TASK with REWARD for STEPS samples, evaluated every 1K samples
# instead of 10K. The run is not the grid's trial to the bit: the 10K evaluation agrees with the
# grid's, later ones do not (button-press default seed 0 at 20K: 1.0 here, 0.1 in results/grid-500k),
# so evaluating more often changes training somewhere (not found yet; see README.md).
# The finished trial's config.json + metrics.csv is committed at once.
# Usage: results/half-samples/run.sh TASK REWARD SEED [STEPS]
set -eu
TASK=$1; REWARD=$2; SEED=$3; STEPS=${4:-20000}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
RUN=results/half-samples/runs/$TASK/$REWARD/seed$SEED
cd "$ROOT"
"$CM" train --task "$TASK" --reward "$REWARD" --steps "$STEPS" --seed "$SEED" --eval-every 1000 --eval-episodes 10 \
  --updates-per-episode 25 --warmup 5000 --buffer-size 100000 --agent hidden_dim=128 \
  --agent std_decay_samples=100000 --agent n_step=3 --out "$RUN" --no-progress
flock /tmp/clipmotion-grid-500k.lock results/commit-trial.sh "results/half-samples: $TASK $REWARD seed $SEED at $STEPS samples, evaluated every 1K" "$RUN"
