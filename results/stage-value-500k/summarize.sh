#!/usr/bin/env bash
# The report of results/stage-value-500k: its stage_value=3 trials next to copies of results/grid-500k's
# trials of the same task and seeds (motion-progress without the option, and the default), then the
# motion fractions, stage traces and forced-close probe of its final agents (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
exec results/option-summarize.sh results/stage-value-500k reward_options.stage_value
