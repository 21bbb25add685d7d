#!/usr/bin/env bash
# One trial of the 500K grid's protocol (results/grid-500k: 25 updates per 100-step episode, n-step 3,
# 5K warm-up, std 0.5 -> 0.1 over 100K samples, the newest 100K transitions, evaluation every 10K
# samples with 10 episodes at the 500-step horizon) with a wider agent: hidden width HIDDEN (default
# 256; the grid's is 128), in results/width-500k/hHIDDEN/runs/TASK/REWARD/seedSEED. A trial there with
# its checkpoints is continued to STEPS. The finished trial's config.json + metrics.csv is committed
# at once, under the grid's lock (trials on both cores commit).
# Usage: results/width-500k/run.sh TASK REWARD SEED [HIDDEN] [STEPS]
set -eu
TASK=$1; REWARD=$2; SEED=$3; HIDDEN=${4:-256}; STEPS=${5:-500000}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=results/width-500k/h$HIDDEN
RUN=$OUT/runs/$TASK/$REWARD/seed$SEED
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
cd "$ROOT"
if [ -f "$RUN/checkpoints/latest" ]; then
  "$CM" train --resume "$RUN" --steps "$STEPS" --no-progress
else
  "$CM" train --task "$TASK" --reward "$REWARD" --steps "$STEPS" \
    --seed "$SEED" --eval-every 10000 --eval-episodes 10 --updates-per-episode 25 --warmup 5000 \
    --buffer-size 100000 --agent hidden_dim="$HIDDEN" --agent std_decay_samples=100000 --agent n_step=3 \
    --out "$RUN" --no-progress
fi
flock /tmp/clipmotion-grid-500k.lock results/commit-trial.sh \
  "results/width-500k: $TASK $REWARD seed $SEED, hidden $HIDDEN, at $STEPS samples" "$RUN"
