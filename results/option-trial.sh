#!/usr/bin/env bash
# One trial with one option, with the 500K grid's agent (results/grid-500k: hidden 128, 25 updates
# per 100-step episode, n-step 3, 5K warm-up, std 0.5 -> 0.1 over 100K samples, the newest 100K
# transitions, evaluation every 10K samples with 10 episodes at the 500-step horizon), in
# OUT/runs/TASK/REWARD/seedSEED. KEY=VALUE is a reward option (`--reward-option KEY=VALUE`), or an
# agent option when KEY starts with "agent." (`agent.preact_l2=0.01` -> `--agent preact_l2=0.01`;
# `agent.hidden_dim=256` replaces the grid's width), or `counterfactual_stages=true`
# (`--counterfactual-stages`, the buffer then holding the newest 100K samples once per stage:
# 100000 x (n + 1) transitions), or `warmup_policy=NAME` (`--warmup-policy NAME`: the warm-up's 5K
# samples acted by the scripted expert, `noisy` or `expert`, instead of uniform random actions);
# REWARD is motion-progress unless given. Several options:
# KEY=VALUE,KEY=VALUE. A trial there with its checkpoints is continued to STEPS
# (an extended run equals an uninterrupted one, tests/test_train_resume.py); else it starts from
# nothing. The finished trial's config.json + metrics.csv is committed at once, under the grid's
# lock (trials on both cores commit).
# Usage: results/option-trial.sh OUT KEY=VALUE TASK SEED STEPS [REWARD]
set -eu
OUT=$1; OPTION=$2; TASK=$3; SEED=$4; STEPS=$5; REWARD=${6:-motion-progress}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
RUN=$OUT/runs/$TASK/$REWARD/seed$SEED
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
declare -A AGENT=([hidden_dim]=128 [std_decay_samples]=100000 [n_step]=3)   # the grid's agent
FLAG=(); LANES=1
IFS=, read -ra OPTIONS <<< "$OPTION"   # several: KEY=VALUE,KEY=VALUE
for one in "${OPTIONS[@]}"; do
  case $one in
    agent.*) one=${one#agent.}; AGENT[${one%%=*}]=${one#*=} ;;
    counterfactual_stages=true)
      FLAG+=(--counterfactual-stages)
      LANES=$("${PYTHON:-$ROOT/.venv/bin/python}" -c 'import sys; from clipmotion.tasks import load_task; print(load_task(sys.argv[1]).n + 1)' "$TASK") ;;
    warmup_policy=*) FLAG+=(--warmup-policy "${one#*=}") ;;
    *) FLAG+=(--reward-option "$one") ;;
  esac
done
for key in "${!AGENT[@]}"; do FLAG+=(--agent "$key=${AGENT[$key]}"); done
cd "$ROOT"
if [ -f "$RUN/checkpoints/latest" ]; then
  "$CM" train --resume "$RUN" --steps "$STEPS" --no-progress
else
  "$CM" train --task "$TASK" --reward "$REWARD" "${FLAG[@]}" --steps "$STEPS" \
    --seed "$SEED" --eval-every 10000 --eval-episodes 10 --updates-per-episode 25 --warmup 5000 \
    --buffer-size $((100000 * LANES)) --out "$RUN" --no-progress
fi
flock /tmp/clipmotion-grid-500k.lock results/commit-trial.sh \
  "$OUT: $TASK $REWARD $OPTION seed $SEED at $STEPS samples" "$RUN"
