#!/usr/bin/env bash
# The report of results/reach-open-500k: its reach_open=true pick-place trials next to copies of
# results/grid-500k's plain motion-progress and default pick-place trials; motion fractions, stage
# traces and the forced-close probe of its final agents (results/option-summarize.sh).
exec "$(dirname "$0")/../option-summarize.sh" results/reach-open-500k reward_options.reach_open
