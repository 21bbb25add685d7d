#!/usr/bin/env bash
# The report of results/held-regrasp-500k: its held_pay=1 + regrasp=true trials next to copies of
# results/grid-500k's trials of the same tasks and seeds (plain motion-progress, and the default),
# then the motion fractions, stage traces and forced-close probe of its final agents
# (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
exec results/option-summarize.sh results/held-regrasp-500k reward_options.held_pay
