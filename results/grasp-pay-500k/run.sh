#!/usr/bin/env bash
# motion-progress with --reward-option grasp_pay=1 (issue 12: stage_pay's per-step pay capped at the
# first grasp's stage, so that grasping sooner pays on every step left but no stage after the grasp pays
# more per step than the grasp itself), the 500K grid's agent and seeds otherwise, against that grid's
# trials on the same task and seeds. A trial that exists here with its checkpoints is continued to STEPS;
# else it starts from nothing (results/option-trial.sh). Each finished trial is committed at once.
# Usage: results/grasp-pay-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/grasp-pay-500k grasp_pay=1 "$1" "$2" "${3:-500000}"
