#!/usr/bin/env bash
# motion-progress with --reward-option scale=0.4 (issue 12: the closeness exp(-d/σ) of every ψ with
# σ = 0.4 m instead of 0.15 m), the 500K grid's agent and seeds otherwise, against that grid's trials
# on the same task and seeds (summarize.sh copies them into baseline/runs). Why: the failing
# pick-place agents of results/grid-500k (seeds 2 and 4) close the gripper and drift 0.45-0.6 m from
# the puck, where exp(-d/0.15) is ~0.02 and flat, so returning to the puck is worth almost nothing
# per step; with σ = 0.4 its slope there is ~4x larger. A trial that exists here with its
# checkpoints is continued to STEPS; else it starts from nothing (results/option-trial.sh). Each
# finished trial is committed at once.
# Usage: results/scale-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/scale-500k scale=0.4 "$1" "$2" "${3:-500000}"
