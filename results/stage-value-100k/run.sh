#!/usr/bin/env bash
# motion-progress with --reward-option stage_value=3 (issue 12: three times the potential's weight w,
# so reaching a stage pays 3 and the within-stage pull 3·Δψ, against a goal step's g = 1), the 500K
# grid's agent and seeds otherwise, at 100K samples, against that grid's trials of motion-progress and
# the default on the same task and seeds (summarize.sh copies them into baseline/runs). A trial that
# exists here with its checkpoints is continued to STEPS; else it starts from nothing
# (results/option-trial.sh). Each finished trial is committed at once.
# Usage: results/stage-value-100k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/stage-value-100k stage_value=3 "$1" "$2" "${3:-100000}"
