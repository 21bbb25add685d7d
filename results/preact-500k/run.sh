#!/usr/bin/env bash
# DDPG with a penalty on the actor's pre-tanh outputs (issue 12: --agent preact_l2=0.001, the
# loss gets + 0.001 * mean ||u||^2 where pi(s) = tanh u, so the actor's gripper output cannot
# settle on tanh's bound where it gets no gradient), the 500K grid's agent and seeds otherwise,
# against that grid's plain trials of the same reward and the default (summarize.sh). An agent
# change, so it is run with REWARD motion-progress and default alike. A trial that exists here with
# its checkpoints is continued to STEPS; else it starts from nothing (results/option-trial.sh).
# Each finished trial is committed at once.
# Usage: results/preact-500k/run.sh TASK SEED [REWARD] [STEPS]
set -eu
exec "$(dirname "$0")/../option-trial.sh" results/preact-500k agent.preact_l2=0.001 "$1" "$2" "${4:-500000}" \
  "${3:-motion-progress}"
