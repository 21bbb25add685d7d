#!/usr/bin/env bash
# motion-progress with grip_gated=true (issue 12) on pick-place at the 500K grid's budget and
# agent (results/grid-500k: hidden 128, 25 updates per 100-step episode, n-step 3, 5K warm-up,
# std 0.5 -> 0.1 over 100K samples, the newest 100K transitions, evaluation every 10K samples
# with 10 episodes at the 500-step horizon), seed by seed against that grid's plain
# motion-progress and default trials (copied into baseline/runs by summarize.sh).
# A trial of results/grip-gated-100k with its checkpoints (seed 0 at 300K, seed 1 at 100K) is
# continued (results/continue-trial.sh; its stored option text "true" rewritten as JSON true,
# the value the command line gives now); else the trial starts from nothing. Training and the
# commit of each finished trial's config.json + metrics.csv: results/option-trial.sh.
# Usage: results/grip-gated-500k/run.sh TASK SEED [STEPS]
set -eu
TASK=$1; SEED=$2; STEPS=${3:-500000}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
RUN=results/grip-gated-500k/runs/$TASK/motion-progress/seed$SEED
FROM=results/grip-gated-100k/runs/$TASK/motion-progress/seed$SEED
PY=${PYTHON:-$ROOT/.venv/bin/python}
cd "$ROOT"
if [ ! -e "$RUN" ] && [ -f "$FROM/checkpoints/latest" ]; then
  PYTHON=$PY results/continue-trial.sh "$FROM" "$RUN"
  "$PY" -c 'import json, sys; p = sys.argv[1]; c = json.load(open(p)); c["reward_options"]["grip_gated"] = True; json.dump(c, open(p, "w"), indent=1)' "$RUN/config.json"
fi
exec results/option-trial.sh results/grip-gated-500k grip_gated=true "$TASK" "$SEED" "$STEPS"
