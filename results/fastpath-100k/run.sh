#!/usr/bin/env bash
# Issue 11 item 5: does the fast path learn like fp32 eager? motion-state, 100K samples,
# the progress-100k agent (hidden 128, 25 updates per episode, n_step 3), one variant:
#   fp32        precision fp32, eager          -> results/fastpath-100k/fp32/
#   bf16-compiled  precision bf16, torch.compile -> results/fastpath-100k/bf16-compiled/
# Usage: results/fastpath-100k/run.sh VARIANT "task1 task2" ["0 1 2"]
# Each trial's config.json + metrics.csv is committed as soon as it finishes.
set -u
VARIANT=$1; TASKS=$2; SEEDS=${3:-0}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=results/fastpath-100k/$VARIANT
T=$("$ROOT/results/fastpath-100k/train-config.sh" "$VARIANT") || exit 2   # an unknown variant
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
for seed in $SEEDS; do
  for task in $TASKS; do
    cd "$ROOT"
    start=$(date +%s)
    "$CM" grid --tasks "$task" --rewards motion-state --seeds "$seed" --steps 100000 --eval-every 10000 --out "$OUT" --train "$T"
    echo "$task seed $seed $VARIANT: $(( $(date +%s) - start )) s wall" >> "$OUT/wall-times.txt"
    results/commit-trial.sh "results/fastpath-100k: $task motion-state $VARIANT seed $seed" \
      "$OUT/runs/$task/motion-state/seed$seed" "$OUT/grid.json" "$OUT/wall-times.txt"
  done
done
