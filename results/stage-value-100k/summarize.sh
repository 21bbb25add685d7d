#!/usr/bin/env bash
# The report of results/stage-value-100k: its stage_value=3 trials next to copies of results/grid-500k's
# trials of the same tasks and seeds (motion-progress with w = 1, and the default), then the motion
# fractions, stage traces and forced-close probe of its final agents (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
exec results/option-summarize.sh results/stage-value-100k reward_options.stage_value
