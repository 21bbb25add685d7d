#!/usr/bin/env bash
# motion-progress with reach_open=true (issue 12: while reaching for an object that is grasped next,
# psi is half the gripper's closeness and half its openness, so the gripper is to arrive open), the
# 500K grid's agent and seeds, against that grid's plain motion-progress and default trials
# (summarize.sh). A trial that exists here with its checkpoints is continued to STEPS, so the budget
# can grow session by session; else it starts from nothing (results/option-trial.sh). Each finished
# trial is committed at once.
# Usage: results/reach-open-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/reach-open-500k reach_open=true "$1" "$2" "${3:-500000}"
