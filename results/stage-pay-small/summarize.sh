#!/usr/bin/env bash
# The report of results/stage-pay-small: its stage_pay=0.1 trials next to copies of results/grid-500k's
# trials of the same tasks and seeds (motion-progress without the pay, and the default), then the
# motion fractions, stage traces and forced-close probe of its final agents (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
exec results/option-summarize.sh results/stage-pay-small reward_options.stage_pay
