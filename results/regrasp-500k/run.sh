#!/usr/bin/env bash
# motion-progress with --reward-option regrasp=true (issue 12: from the first grasp up to the goal, the
# stage falls back to "grasp next" when the gripper is more than 5 cm from the grasped object, so an
# agent that drops the puck is led back to it by the grasp stage's ψ), the 500K grid's agent and seeds
# otherwise, against that grid's trials on the same task and seeds (summarize.sh copies them into
# baseline/runs). A trial that exists here with its checkpoints is continued to STEPS; else it starts
# from nothing (results/option-trial.sh). Each finished trial is committed at once.
# Usage: results/regrasp-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/regrasp-500k regrasp=true "$1" "$2" "${3:-500000}"
