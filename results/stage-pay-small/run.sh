#!/usr/bin/env bash
# motion-progress with --reward-option stage_pay=0.1 (issue 12: a tenth of results/stage-pay-500k's
# per-step stage pay, k'/n·0.1 a step; that dose held pick-place agents at the puck (0.90 at 500K) but
# made drawer-open and plate-slide-side agents linger at their second stage (0.0 at 100K)), the 500K
# grid's agent and seeds otherwise, against that grid's trials of motion-progress and the default on
# the same task and seeds (summarize.sh copies them into baseline/runs). A trial that exists here with
# its checkpoints is continued to STEPS; else it starts from nothing (results/option-trial.sh). Each
# finished trial is committed at once.
# Usage: results/stage-pay-small/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/stage-pay-small stage_pay=0.1 "$1" "$2" "${3:-100000}"
