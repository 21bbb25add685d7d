#!/usr/bin/env bash
# The report of results/crm-500k: each counterfactual-stages trial next to copies (config + metrics,
# under baseline/runs) of the 500K grid's default and motion-progress trials of the same task and
# seed; and what every CRM agent does (motion fractions, from its git-ignored final checkpoint).
set -eu
cd "$(dirname "$0")/../.."
CM=${CLIPMOTION:-.venv/bin/clipmotion}
OUT=results/crm-500k
for run in "$OUT"/runs/*/motion-progress/seed*; do
  [ -f "$run/metrics.csv" ] || continue
  task=$(basename "$(dirname "$(dirname "$run")")"); seed=$(basename "$run")
  for reward in default motion-progress; do
    from=results/grid-500k/runs/$task/$reward/$seed
    to=$OUT/baseline/runs/$task/$reward/$seed
    mkdir -p "$to"
    cp "$from/config.json" "$from/metrics.csv" "$to/"
  done
done
"$CM" report "$OUT" --out "$OUT" --split counterfactual_stages --baseline "default (counterfactual_stages=False)"
results/motion-fractions.sh "$OUT/motion-fractions.md" "$OUT"/runs/*/*/seed*
