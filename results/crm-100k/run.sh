#!/usr/bin/env bash
# motion-progress with counterfactual stages (CRM) at 100K samples: the agent and budget of
# results/progress-100k/n3 (hidden 128, 25 updates per 100-step episode, n-step 3), with
# `"counterfactual_stages": true`, so its trials compare with progress-100k's seed by seed.
# Each trial's config.json + metrics.csv is committed as soon as it finishes.
# Usage: results/crm-100k/run.sh "task1 task2" ["0 1 2"]
set -u
TASKS=$1; SEEDS=${2:-0}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=results/crm-100k
T='{"updates_per_episode": 25, "warmup_samples": 5000, "eval_episodes": 10, "counterfactual_stages": true, "agent": {"hidden_dim": 128, "std_decay_samples": 100000, "n_step": 3}}'
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
for seed in $SEEDS; do
  for task in $TASKS; do
    cd "$ROOT"
    "$CM" grid --tasks "$task" --rewards motion-progress --seeds "$seed" --steps 100000 --eval-every 10000 \
      --out "$OUT" --train "$T"
    results/commit-trial.sh "results/crm-100k: $task motion-progress + counterfactual stages seed $seed" \
      "$OUT/runs/$task/motion-progress/seed$seed" "$OUT/grid.json"
  done
done
