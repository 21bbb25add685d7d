#!/usr/bin/env bash
# The report of results/stage-pay-quarter-500k: its stage_pay=0.25 trials next to copies of
# results/grid-500k's trials of the same tasks and seeds (motion-progress without the option, the
# default) and of results/stage-pay-500k's stage_pay=1 trials (baseline/stage-pay-1), so that one
# report shows the pay at 0, 0.25 and 1; then the motion fractions, stage traces and the
# forced-close probe of its final agents (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
for task in $(ls results/stage-pay-quarter-500k/runs); do
  for run in results/stage-pay-500k/runs/$task/motion-progress/seed*; do
    to=results/stage-pay-quarter-500k/baseline/stage-pay-1/$task/motion-progress/$(basename "$run")
    mkdir -p "$to" && cp "$run/config.json" "$run/metrics.csv" "$to/"
  done
done
exec results/option-summarize.sh results/stage-pay-quarter-500k reward_options.stage_pay
