#!/usr/bin/env bash
# The report of results/stage-pay-500k: its stage_pay=1 trials next to copies of results/grid-500k's
# trials of the same tasks and seeds: motion-progress without the option, the default, and the paper's
# motion-state, whose per-step pay stage_pay borrows; then the motion fractions, stage traces and the
# forced-close probe of its final agents (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
for task in $(ls results/stage-pay-500k/runs); do
  for run in results/grid-500k/runs/$task/motion-state/seed*; do
    to=results/stage-pay-500k/baseline/runs/$task/motion-state/$(basename "$run")
    mkdir -p "$to" && cp "$run/config.json" "$run/metrics.csv" "$to/"
  done
done
exec results/option-summarize.sh results/stage-pay-500k reward_options.stage_pay
