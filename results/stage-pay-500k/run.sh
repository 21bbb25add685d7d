#!/usr/bin/env bash
# motion-progress with --reward-option stage_pay=1 (issue 12: every step also pays k'/n for the
# stage reached, the per-step density of the paper's motion-state without its cycles), the 500K
# grid's agent and seeds otherwise, against that grid's trials of motion-progress, motion-state and
# the default on the same task and seeds (summarize.sh copies them into baseline/runs). A trial
# that exists here with its checkpoints is continued to STEPS; else it starts from nothing
# (results/option-trial.sh). Each finished trial is committed at once.
# Usage: results/stage-pay-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/stage-pay-500k stage_pay=1 "$1" "$2" "${3:-500000}"
