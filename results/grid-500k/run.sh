#!/usr/bin/env bash
# One trial of the 500K grid (issue 13): TASK REWARD SEED, extended to 500K samples.
#
# Every trial has the same agent and budget (DDPG, hidden 128, 25 updates per 100-step
# episode, n-step 3, 5K warm-up, exploration std 0.5 -> 0.1 over the first 100K samples,
# the newest 100K transitions in the replay buffer, evaluation every 10K samples at the
# 500-step horizon with 10 episodes). Where a shorter trial of exactly that configuration
# exists locally (results/progress-300k, results/progress-100k/n3, results/fastpath-100k/fp32,
# newest first), its folder is copied (config.json with buffer_size 100000, metrics.csv, the
# last checkpoint) and resumed: up to 100K samples a 100K ring and "keep everything" hold
# the same transitions, so the result equals a trial trained to 500K from the start. Else
# the trial starts from nothing with the same --train. The finished trial's config.json +
# metrics.csv is committed at once (results/commit-trial.sh), and REPORT.md with it (report.sh).
#
# Usage: results/grid-500k/run.sh TASK REWARD SEED [STEPS]
set -eu
TASK=$1; REWARD=$2; SEED=$3; STEPS=${4:-500000}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=results/grid-500k
T='{"updates_per_episode": 25, "warmup_samples": 5000, "eval_episodes": 10, "buffer_size": 100000, "agent": {"hidden_dim": 128, "std_decay_samples": 100000, "n_step": 3}}'
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
PY=${PYTHON:-$ROOT/.venv/bin/python}
cd "$ROOT"
to=$OUT/runs/$TASK/$REWARD/seed$SEED
if [ ! -e "$to" ]; then
  for src in results/progress-300k/runs results/progress-100k/n3/runs results/fastpath-100k/fp32/runs; do
    from=$src/$TASK/$REWARD/seed$SEED
    if [ -f "$from/checkpoints/latest" ]; then
      PYTHON=$PY results/continue-trial.sh "$from" "$to"
      break
    fi
  done
fi
"$CM" grid --tasks "$TASK" --rewards "$REWARD" --seeds "$SEED" --steps "$STEPS" --eval-every 10000 \
  --out "$OUT" --train "$T"
# commit the trial, then REPORT.md from the committed trials, under one lock: with a worker per
# core the last one to finish always regenerates the report after every trial commit, so that
# main's REPORT.md matches main's trials (tests/test_results_reports.py) whenever a session stops
flock /tmp/clipmotion-grid-500k.lock sh -c 'results/commit-trial.sh "$1" "$2" "$3" && results/grid-500k/report.sh --commit' \
  _ "results/grid-500k: $TASK $REWARD seed $SEED at $STEPS samples" "$to" "$OUT/grid.json"
