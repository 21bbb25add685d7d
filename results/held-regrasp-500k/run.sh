#!/usr/bin/env bash
# motion-progress with --reward-option held_pay=1 --reward-option regrasp=true (issue 12): held_pay's
# per-step pay k'/n on the stages from the first grasp on, with the stage falling back to "grasp next"
# when the puck is let go short of the goal, so the pay is only earned with the puck in hand. Why:
# results/held-pay-500k's failing seeds (0 and 1) move the puck, drop it and linger 0.2-0.4 m away at
# the goal-next stage, where every step paid 3/4 (its stage-trace.md). The 500K grid's agent and seeds
# otherwise (results/option-trial.sh). Each finished trial is committed at once.
# Usage: results/held-regrasp-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/held-regrasp-500k held_pay=1,regrasp=true "$1" "$2" "${3:-500000}"
