#!/usr/bin/env bash
# motion-progress with --reward-option stage_value=3 on pick-place at 500K (issue 12: three times the
# potential's weight w, so reaching a stage pays 3 and the within-stage pull 3·Δψ against a goal step's
# g = 1, and the per-step state pay (1 − γ_a)·Φ that γ = 1 shaping leaves is three times as large), the
# 500K grid's agent and seeds otherwise, against that grid's trials of motion-progress (w = 1) and the
# default on the same seeds (summarize.sh copies them into baseline/runs). A trial that exists here with
# its checkpoints is continued to STEPS; else it starts from nothing (results/option-trial.sh). Each
# finished trial is committed at once.
# Usage: results/stage-value-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/stage-value-500k stage_value=3 "$1" "$2" "${3:-500000}"
