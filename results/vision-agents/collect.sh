#!/bin/bash
# The paper's data recipe with real agents (issue 15, item 1), for the six paper tasks.
#
#   train set  datasets/agents/<task>: 200 episodes (20K pairs): scripted expert 20%,
#              noisy expert 20%, uniform random 10%, and 50% trained state-reward agents
#              (seeds 0 and 1 of every reward that has a run; each at 20K samples = not
#              well-trained, and at 100K = well-trained), seed 0.
#   held-out   datasets/agents-heldout/<task>: 40 episodes (4K pairs) of agents the train
#              set never saw (seed 2 of each reward, at 30K and 100K samples), seed 1000.
#
# Labels: the state labeller. Agent runs: results/progress-100k/n3 (drawer-open,
# plate-slide-side, pick-place, push-back) and results/fastpath-100k (button-press,
# window-close; only motion-state agents exist there). Their checkpoints are not in git
# (results/**/checkpoints/ is ignored): rerun those trials first (their READMEs), or let
# rebuild.sh rerun them into a scratch folder (AGENT_RUNS=… then points here at it).
#
# Usage: bash results/vision-agents/collect.sh [CLIPMOTION] [TASK...]
set -euo pipefail
CM=${1:-clipmotion}; shift || true
TASKS=${*:-pick-place-v3 drawer-open-v3 plate-slide-side-v3 push-back-v3 button-press-v3 window-close-v3}
P=${AGENT_RUNS:-results/progress-100k/n3/runs}   # rebuild.sh points this at its rebuilt trials
F=${FASTPATH:-results/fastpath-100k}   # rebuild.sh points this at its rebuilt trials too

source results/vision-agents/recipe-agents.sh   # recipe_agents TASK: TRAIN and HELD

for task in $TASKS; do
  recipe_agents "$task" || exit 2
  n=$(echo $TRAIN | wc -w)
  w=$(python3 -c "print(round(0.5 / (2 * $n), 4))")
  mix="expert=0.2,noisy=0.2,random=0.1"
  for a in $TRAIN; do mix="$mix,agent:$a@20000=$w,agent:$a@100000=$w"; done
  echo "== $task train: $mix"
  $CM collect --task "$task" --samples 20000 --out "datasets/agents/$task" --policy-mix "$mix" --seed 0 --no-progress
  held=""
  for a in $HELD; do held="$held,agent:$a@30000=1,agent:$a@100000=1"; done
  echo "== $task held-out: ${held#,}"
  $CM collect --task "$task" --samples 4000 --out "datasets/agents-heldout/$task" --policy-mix "${held#,}" --seed 1000 --no-progress
done
