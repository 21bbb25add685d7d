#!/usr/bin/env bash
# The report of results/preact-500k: its preact_l2=0.001 trials next to copies of results/grid-500k's
# trials of the same tasks, rewards and seeds without the penalty (and the default's); motion
# fractions, stage traces and the forced-close probe of its final agents (results/option-summarize.sh).
exec "$(dirname "$0")/../option-summarize.sh" results/preact-500k agent.preact_l2 'default (preact_l2=0.0)'
