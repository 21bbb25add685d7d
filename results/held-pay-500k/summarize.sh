#!/usr/bin/env bash
# The report of results/held-pay-500k: its held_pay=1 trials next to copies of results/grid-500k's
# trials of the same tasks and seeds (motion-progress without the pay, and the default), then the
# motion fractions, stage traces and forced-close probe of its final agents (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
exec results/option-summarize.sh results/held-pay-500k reward_options.held_pay
