#!/usr/bin/env bash
# The report of results/grasp-pay-500k: its grasp_pay=1 trials next to copies of results/grid-500k's
# trials of the same task and seeds (motion-progress without the option, and the default), then the
# motion fractions, stage traces and forced-close probe of its final agents (results/option-summarize.sh).
set -eu
cd "$(dirname "$0")/../.."
exec results/option-summarize.sh results/grasp-pay-500k reward_options.grasp_pay
