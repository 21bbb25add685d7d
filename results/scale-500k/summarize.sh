#!/usr/bin/env bash
# The report of results/scale-500k: its scale=0.4 trials next to copies of results/grid-500k's
# trials of the same tasks and seeds (motion-progress with σ = 0.15, and the default), then the
# motion fractions, stage traces and forced-close probe of its final agents (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
exec results/option-summarize.sh results/scale-500k reward_options.scale
