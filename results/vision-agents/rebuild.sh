#!/bin/bash
# Rebuild, on a machine that has none of the ignored files, what an image-reward trial of one task
# needs: models/agents/<task>/{motion-image,zsrm}.safetensors and their datasets.
#
#   1. reruns the 100K state-reward trials that collect.sh draws its agents from (the committed
#      configs of results/progress-100k/n3: seeds 0-2 of default, motion-progress and
#      motion-state where a committed run exists), two at a time, into SCRATCH/n3 with their
#      checkpoints (the committed run folders are left alone); each rebuilt metrics.csv is
#      compared with the committed one and the first differing row is printed, and their config.json +
#      metrics.csv are copied to results/vision-agents/<task>/rebuilt-agents/runs/ (for git);
#   2. collect.sh on those agents (AGENT_RUNS=SCRATCH/n3/runs): datasets/agents{,-heldout}/<task>;
#   3. train.sh, the two models side by side (KINDS=motion, KINDS=zsrm), at PRECISION (bf16 by
#      default; PRECISION=fp32 on a CPU without bf16 units, where bf16 is slower);
#   4. potential.sh: the one-frame image potential psi-hat (models/agents/<task>/potential.safetensors,
#      its metrics with the stage gate's thresholds in results/vision-agents/<task>/potential-metrics.json),
#      which motion-image-progress's potential-next and gate-next arms read.
#
# Only the tasks of results/progress-100k/n3 (drawer-open, plate-slide-side, pick-place,
# push-back): button-press and window-close draw on results/fastpath-100k's bf16-compiled runs.
#
# Usage: [PRECISION=fp32] bash results/vision-agents/rebuild.sh CLIPMOTION TASK [SCRATCH]
set -euo pipefail
CM=$1 TASK=$2 SCRATCH=${3:-/tmp/clipmotion-rebuild}
COMMITTED=results/progress-100k/n3/runs
case $TASK in
  drawer-open-v3|plate-slide-side-v3|pick-place-v3|push-back-v3) ;;
  *) echo "rebuild.sh: $TASK is not one of results/progress-100k/n3's tasks" \
       "(drawer-open-v3, plate-slide-side-v3, pick-place-v3, push-back-v3)" >&2; exit 2 ;;
esac
T=$(results/progress-100k/train-config.sh 3)  # the committed trials' own --train

trials=()
for r in default motion-progress motion-state; do
  for s in 0 1 2; do [ -d "$COMMITTED/$TASK/$r/seed$s" ] && trials+=("$r $s"); done
done
echo "== 1. ${#trials[@]} agent trials of $TASK into $SCRATCH/n3"
export CM TASK SCRATCH T
printf '%s\n' "${trials[@]}" | xargs -P 2 -I{} bash -c 'set -- {}
  "$CM" grid --tasks "$TASK" --rewards "$1" --seeds "$2" --steps 100000 --eval-every 10000 \
    --out "$SCRATCH/n3" --train "$T" > "$SCRATCH-$TASK-$1-$2.log" 2>&1'
for t in "${trials[@]}"; do
  set -- $t
  python3 - "$COMMITTED/$TASK/$1/seed$2/metrics.csv" "$SCRATCH/n3/runs/$TASK/$1/seed$2/metrics.csv" <<'EOF'
import csv, sys
old, new = ([r for r in csv.DictReader(open(p))] for p in sys.argv[1:])
keep = [k for k in old[0] if k != "wall_s"]
diff = next((i for i, (a, b) in enumerate(zip(old, new)) if any(a[k] != b[k] for k in keep)), None)
where = sys.argv[2].split("/runs/")[1].rsplit("/", 1)[0]
if diff is None and len(old) == len(new):
    print(f"   {where}: metrics.csv as committed (apart from wall_s)")
else:
    i = diff if diff is not None else min(len(old), len(new))
    print(f"   {where}: differs from the committed metrics.csv from row {i} on (another CPU's kernels)")
EOF
done

KEEP=results/vision-agents/$TASK/rebuilt-agents/runs   # what the datasets' agents were: config + metrics, for git
for t in "${trials[@]}"; do
  set -- $t
  mkdir -p "$KEEP/$TASK/$1/seed$2"
  cp "$SCRATCH/n3/runs/$TASK/$1/seed$2/config.json" "$SCRATCH/n3/runs/$TASK/$1/seed$2/metrics.csv" "$KEEP/$TASK/$1/seed$2/"
done
echo "   their config.json + metrics.csv copied to $KEEP (commit them with the models' metrics)"

echo "== 2. datasets of $TASK"
AGENT_RUNS=$SCRATCH/n3/runs bash results/vision-agents/collect.sh "$CM" "$TASK"

echo "== 3. models of $TASK (precision ${PRECISION:-bf16})"
KINDS=motion bash results/vision-agents/train.sh "$CM" "$TASK" > "$SCRATCH-$TASK-motion.log" 2>&1 &
KINDS=zsrm bash results/vision-agents/train.sh "$CM" "$TASK" > "$SCRATCH-$TASK-zsrm.log" 2>&1
wait $!
tail -n 3 "$SCRATCH-$TASK-motion.log" "$SCRATCH-$TASK-zsrm.log"

echo "== 4. image potential of $TASK"
bash results/vision-agents/potential.sh "$CM" "$TASK" > "$SCRATCH-$TASK-potential.log" 2>&1
tail -n 3 "$SCRATCH-$TASK-potential.log"
