#!/usr/bin/env bash
# motion-progress with grasp_closing=false (issue 12: the grasp stage's psi is the gripper's
# closeness alone, closing pays nothing by itself), the 500K grid's agent and seeds, against that
# grid's plain motion-progress and default trials (summarize.sh). A trial that exists here with its
# checkpoints is continued to STEPS, so the budget can grow session by session; else it starts
# from nothing (results/option-trial.sh). Each finished trial is committed at once.
# Usage: results/grasp-closing-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/grasp-closing-500k grasp_closing=false "$1" "$2" "${3:-500000}"
