#!/usr/bin/env bash
# motion-progress with --reward-option stage_pay=0.25 (issue 12): a quarter of results/stage-pay-500k's
# per-step stage pay (every step also pays 0.25·k'/n for the stage reached). stage_pay=1 took pick-place
# to 0.90 at 500K but made every drawer-open and plate-slide-side agent linger (0.0 at 100K); this
# measures whether a smaller pay keeps the first and loses the second. The 500K grid's agent and seeds
# otherwise (results/option-trial.sh); summarize.sh copies the baselines. A trial that exists here with
# its checkpoints is continued to STEPS; else it starts from nothing. Each finished trial is committed at once.
# Usage: results/stage-pay-quarter-500k/run.sh TASK SEED [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/stage-pay-quarter-500k stage_pay=0.25 "$1" "$2" "${3:-500000}"
