#!/usr/bin/env bash
# Queue of 100K-sample trials: n-step N, the given tasks, rewards and seeds (default: seed 0).
# Usage: results/progress-100k/run.sh N "task1 task2" "reward1 reward2" ["0 1 2"]
# Each trial's config.json + metrics.csv is committed as soon as it finishes.
set -u
N=$1; TASKS=$2; REWARDS=$3; SEEDS=${4:-0}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=results/progress-100k/n$N
T=$("$ROOT/results/progress-100k/train-config.sh" "$N")
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
for seed in $SEEDS; do
  for reward in $REWARDS; do
    for task in $TASKS; do
      cd "$ROOT"
      "$CM" grid --tasks "$task" --rewards "$reward" --seeds "$seed" --steps 100000 --eval-every 10000 --out "$OUT" --train "$T"
      results/commit-trial.sh "results/progress-100k: $task $reward n_step=$N seed $seed" \
        "$OUT/runs/$task/$reward/seed$seed" "$OUT/grid.json"
    done
  done
done
