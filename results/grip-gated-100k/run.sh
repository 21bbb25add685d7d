#!/usr/bin/env bash
# motion-progress with grip_gated (issue 12): the agent and budget of results/progress-100k/n3
# (hidden 128, 25 updates per 100-step episode, n-step 3, 5K warm-up, std 0.5 -> 0.1 over
# 100K samples, evaluation every 10K samples, 10 episodes at the 500-step horizon) with the
# reward option grip_gated=true, so its trials compare with progress-100k's seed by seed.
# A trial that exists is resumed to STEPS with the replay window of results/progress-300k
# (buffer_size 100000: the newest 100K transitions, set in its config.json first; up to 100K
# samples that is what it had), so that it compares with those trials. Each trial's
# config.json + metrics.csv is committed as soon as it finishes.
# Usage: results/grip-gated-100k/run.sh TASK SEED [STEPS]
set -eu
TASK=$1; SEED=$2; STEPS=${3:-100000}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
RUN=results/grip-gated-100k/runs/$TASK/motion-progress/seed$SEED
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
cd "$ROOT"
if [ -f "$RUN/config.json" ]; then
  "${PYTHON:-$ROOT/.venv/bin/python}" -c 'import json, sys; p = sys.argv[1]; c = json.load(open(p)); c["buffer_size"] = 100000; json.dump(c, open(p, "w"), indent=1)' "$RUN/config.json"
  "$CM" train --resume "$RUN" --steps "$STEPS" --no-progress
else
  "$CM" train --task "$TASK" --reward motion-progress --reward-option grip_gated=true --steps "$STEPS" \
    --seed "$SEED" --eval-every 10000 --eval-episodes 10 --updates-per-episode 25 --warmup 5000 \
    --agent hidden_dim=128 --agent std_decay_samples=100000 --agent n_step=3 --out "$RUN" --no-progress
fi
results/commit-trial.sh "results/grip-gated-100k: $TASK motion-progress grip_gated seed $SEED at $STEPS samples" "$RUN"
