#!/usr/bin/env bash
# motion-progress with --reward-option held_pay=1 (issue 12: stage_pay=1's per-step pay k'/n, on the
# stages from the task's first grasp on only; tasks without a grasp get plain motion-progress), the
# 500K grid's agent and seeds otherwise, against that grid's trials on the same task and seeds
# (summarize.sh copies them into baseline/runs). A trial that exists here with its checkpoints is
# continued to STEPS; else it starts from nothing (results/option-trial.sh). Each finished trial is
# committed at once.
# Usage: results/held-pay-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/held-pay-500k held_pay=1 "$1" "$2" "${3:-500000}"
