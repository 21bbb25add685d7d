#!/bin/bash
# Rebuild, on a machine that has none of the ignored files, what an image-reward trial of one task
# needs: models/agents/<task>/{motion-image,zsrm}.safetensors and their datasets.
#
#   1. reruns the 100K state-reward trials that collect.sh draws its agents from, two at a time,
#      into SCRATCH with their checkpoints (the committed run folders are left alone):
#      - drawer-open, plate-slide-side, pick-place, push-back: the committed configs of
#        results/progress-100k/n3 (seeds 0-2 of default, motion-progress and motion-state where a
#        committed run exists), into SCRATCH/n3;
#      - button-press, window-close: results/fastpath-100k's motion-state trials (fp32 seeds 0-2,
#        bf16-compiled seeds 0 and 2), into SCRATCH/fastpath-100k/<variant>;
#      each rebuilt metrics.csv is compared with the committed one and the first differing row is
#      printed, and their config.json + metrics.csv are copied to
#      results/vision-agents/<task>/rebuilt-agents/ (for git);
#   2. collect.sh on those agents (AGENT_RUNS / FASTPATH point it at SCRATCH):
#      datasets/agents{,-heldout}/<task>;
#   3. train.sh, the two models side by side (KINDS=motion, KINDS=zsrm), at PRECISION (bf16 by
#      default; PRECISION=fp32 on a CPU without bf16 matrix units, where bf16 is slower);
#   4. potential.sh: the one-frame image potential psi-hat (models/agents/<task>/potential.safetensors,
#      its metrics with the stage gate's thresholds in results/vision-agents/<task>/potential-metrics.json),
#      which motion-image-progress's potential-next and gate-next arms read; POTENTIAL=0 skips it
#      (the motion-image and zsrm arms of results/image-100k do not read it).
#
# DRY_RUN=1 prints the agent trials (committed run|rebuilt run|grid out|reward|seed|--train) and stops.
#
# Usage: [PRECISION=fp32] [POTENTIAL=0] [DRY_RUN=1] bash results/vision-agents/rebuild.sh CLIPMOTION TASK [SCRATCH]
set -euo pipefail
CM=$1 TASK=$2 SCRATCH=${3:-/tmp/clipmotion-rebuild}
export CM TASK SCRATCH
trials=()   # "COMMITTED_RUN|REBUILT_RUN|GRID_OUT|REWARD|SEED|TRAIN_JSON", one per agent trial
source results/vision-agents/recipe-agents.sh   # recipe_agents TASK: TRAIN and HELD, collect.sh's agents
P=results/progress-100k/n3/runs F=results/fastpath-100k   # where the committed trials are
recipe_agents "$TASK" || exit 2
for c in $TRAIN $HELD; do
  s=${c##*/seed}
  case $c in
    $P/*)  # results/progress-100k/n3/runs/TASK/REWARD/seedS
      r=${c#$P/$TASK/}; r=${r%%/*}
      T=$(results/progress-100k/train-config.sh 3)   # the committed trials' own --train
      trials+=("$c|$SCRATCH/n3/runs/${c#$P/}|$SCRATCH/n3|$r|$s|$T") ;;
    $F/*)  # results/fastpath-100k/VARIANT/runs/TASK/motion-state/seedS
      v=${c#$F/}; v=${v%%/*}
      T=$(results/fastpath-100k/train-config.sh "$v")   # the committed trials' own --train
      trials+=("$c|$SCRATCH/fastpath-100k/${c#$F/}|$SCRATCH/fastpath-100k/$v|motion-state|$s|$T") ;;
  esac
done
if [ "${DRY_RUN:-0}" = 1 ]; then printf '%s\n' "${trials[@]}"; exit 0; fi

echo "== 1. ${#trials[@]} agent trials of $TASK into $SCRATCH"
mkdir -p "$SCRATCH"
printf '%s\n' "${trials[@]}" | xargs -P 2 -d '\n' -n 1 bash -c 'IFS="|" read -r c run out r s T <<< "$1"
  mkdir -p "$out"; "$CM" grid --tasks "$TASK" --rewards "$r" --seeds "$s" --steps 100000 --eval-every 10000 \
    --out "$out" --train "$T" > "$out/$TASK-$r-$s.log" 2>&1' _
for t in "${trials[@]}"; do
  IFS="|" read -r c run out r s T <<< "$t"
  python3 - "$c/metrics.csv" "$run/metrics.csv" <<'EOF'
import csv, sys
old, new = ([r for r in csv.DictReader(open(p))] for p in sys.argv[1:])
keep = [k for k in old[0] if k != "wall_s"]
diff = next((i for i, (a, b) in enumerate(zip(old, new)) if any(a[k] != b[k] for k in keep)), None)
where = sys.argv[1].rsplit("/metrics.csv", 1)[0]
if diff is None and len(old) == len(new):
    print(f"   {where}: metrics.csv as committed (apart from wall_s)")
else:
    i = diff if diff is not None else min(len(old), len(new))
    print(f"   {where}: differs from the committed metrics.csv from row {i} on (another CPU's kernels)")
EOF
done

KEEP=results/vision-agents/$TASK/rebuilt-agents   # what the datasets' agents were: config + metrics, for git
for t in "${trials[@]}"; do
  IFS="|" read -r c run out r s T <<< "$t"
  case $c in
    results/progress-100k/n3/*) dest=$KEEP/runs/${c#results/progress-100k/n3/runs/} ;;
    *) dest=$KEEP/${c#results/} ;;   # fastpath-100k/<variant>/runs/...
  esac
  mkdir -p "$dest"
  cp "$run/config.json" "$run/metrics.csv" "$dest/"
done
echo "   their config.json + metrics.csv copied under $KEEP (commit them with the models' metrics)"

echo "== 2. datasets of $TASK"
AGENT_RUNS=$SCRATCH/n3/runs FASTPATH=$SCRATCH/fastpath-100k bash results/vision-agents/collect.sh "$CM" "$TASK"

echo "== 3. models of $TASK (precision ${PRECISION:-bf16})"
KINDS=motion bash results/vision-agents/train.sh "$CM" "$TASK" > "$SCRATCH-$TASK-motion.log" 2>&1 &
KINDS=zsrm bash results/vision-agents/train.sh "$CM" "$TASK" > "$SCRATCH-$TASK-zsrm.log" 2>&1
wait $!
tail -n 3 "$SCRATCH-$TASK-motion.log" "$SCRATCH-$TASK-zsrm.log"

if [ "${POTENTIAL:-1}" = 0 ]; then echo "== 4. image potential of $TASK: skipped (POTENTIAL=0)"; exit 0; fi
echo "== 4. image potential of $TASK"
bash results/vision-agents/potential.sh "$CM" "$TASK" > "$SCRATCH-$TASK-potential.log" 2>&1
tail -n 3 "$SCRATCH-$TASK-potential.log"
