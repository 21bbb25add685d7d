#!/usr/bin/env bash
# motion-progress with counterfactual stages (CRM) at 500K samples: the agent, budget and
# evaluation of results/grid-500k (hidden 128, 25 updates per 100-step episode, n-step 3, 5K
# warm-up, std 0.5 -> 0.1 over 100K samples, evaluation every 10K samples, 10 episodes at the
# 500-step horizon) with --counterfactual-stages. The replay window is the grid's newest 100K
# samples: every sample is stored once per stage (n + 1 lanes), so the buffer holds
# 100000 x (n + 1) transitions (500000 for pick-place's 4 motions). A trial there with its
# checkpoints is continued to STEPS. The finished trial's config.json + metrics.csv is
# committed at once, under the grid's lock (trials on both cores commit).
# Usage: results/crm-500k/run.sh TASK SEED [STEPS]
set -eu
TASK=$1; SEED=$2; STEPS=${3:-500000}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=results/crm-500k
RUN=$OUT/runs/$TASK/motion-progress/seed$SEED
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
cd "$ROOT"
LANES=$("${PYTHON:-$ROOT/.venv/bin/python}" -c 'import sys; from clipmotion.tasks import load_task; print(load_task(sys.argv[1]).n + 1)' "$TASK")
if [ -f "$RUN/checkpoints/latest" ]; then
  "$CM" train --resume "$RUN" --steps "$STEPS" --no-progress
else
  "$CM" train --task "$TASK" --reward motion-progress --counterfactual-stages --steps "$STEPS" \
    --seed "$SEED" --eval-every 10000 --eval-episodes 10 --updates-per-episode 25 --warmup 5000 \
    --buffer-size $((100000 * LANES)) --agent hidden_dim=128 --agent std_decay_samples=100000 --agent n_step=3 \
    --out "$RUN" --no-progress
fi
flock /tmp/clipmotion-grid-500k.lock results/commit-trial.sh \
  "results/crm-500k: $TASK motion-progress + counterfactual stages seed $SEED at $STEPS samples" "$RUN"
