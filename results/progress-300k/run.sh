#!/usr/bin/env bash
# Extend finished 100K-sample trials of results/progress-100k/n3 to STEPS samples (default
# 300K): the trial's folder is copied (config, metrics, its last checkpoint) into
# results/progress-300k/runs/… and resumed there by `clipmotion grid --steps STEPS`, with the
# same --train as the 100K grid (so exploration std still decays over the first 100K
# samples, as it did in the trial being extended) and the replay window of those trials
# (buffer_size 100000: the newest 100K transitions). Each trial's config.json + metrics.csv
# is committed as soon as it finishes.
# Usage: results/progress-300k/run.sh "task1 task2" "reward1 reward2" ["0 1 2"] [STEPS]
set -u
TASKS=$1; REWARDS=$2; SEEDS=${3:-0}; STEPS=${4:-300000}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
SRC=results/progress-100k/n3
OUT=results/progress-300k
T='{"updates_per_episode": 25, "warmup_samples": 5000, "eval_episodes": 10, "agent": {"hidden_dim": 128, "std_decay_samples": 100000, "n_step": 3}}'
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
PY=${PYTHON:-$ROOT/.venv/bin/python}
for seed in $SEEDS; do
  for reward in $REWARDS; do
    for task in $TASKS; do
      cd "$ROOT"
      from=$SRC/runs/$task/$reward/seed$seed
      to=$OUT/runs/$task/$reward/seed$seed
      if [ ! -e "$to" ]; then
        PYTHON=$PY results/continue-trial.sh "$from" "$to"
      fi
      "$CM" grid --tasks "$task" --rewards "$reward" --seeds "$seed" --steps "$STEPS" --eval-every 10000 \
        --out "$OUT" --train "$T"
      results/commit-trial.sh "results/progress-300k: $task $reward seed $seed extended to $STEPS samples" \
        "$to" "$OUT/grid.json"
    done
  done
done
