#!/bin/bash
# Continue a finished 100K image-reward trial (results/image-100k/run.sh) to STEPS samples in
# results/image-200k, its 100K folder left as committed: the trial's config.json, metrics.csv,
# refresh.csv and last checkpoint (agent, replay buffer, sampler, the reward's own state) are
# copied to the same place under results/image-200k (results/continue-trial.sh, BUFFER_SIZE=keep),
# and `clipmotion train --resume` goes on from there with the same config (only `steps` grows;
# buffer_size 0 keeps every sample, the exploration noise stays at its final std after
# std_decay_samples). The checkpoint must be there (the ignored checkpoints/ folder of the run),
# else this stops before touching anything.
#
#   results/image-100k/measure/runs/T/R/seedS  -> results/image-200k/measure/runs/T/R/seedS
#   results/image-gate/ARM/runs/T/R/seedS      -> results/image-200k/ARM/runs/T/R/seedS
#
# The finished trial's config.json, metrics.csv and refresh.csv are committed.
# Usage: bash results/image-200k/continue.sh CLIPMOTION FROM_RUN [STEPS (default 200000)]
set -euo pipefail
CM=$1 FROM=${2%/} STEPS=${3:-200000}
case $FROM in
  results/image-100k/*/runs/*|results/image-gate/*/runs/*) ;;
  *) echo "FROM_RUN must be a run folder under results/image-100k or results/image-gate, got $FROM" >&2; exit 2 ;;
esac
[ -f "$FROM/checkpoints/latest" ] || { echo "$FROM has no checkpoints/latest: rerun the trial first" >&2; exit 2; }
latest=$(cat "$FROM/checkpoints/latest")
RESULTS=results/image-200k
TO=$RESULTS/${FROM#results/*/}
[ -e "$TO" ] && { echo "$TO exists: remove it to start the continuation again" >&2; exit 2; }
rm -rf "$TO.partial"   # what a copy that stopped halfway left
BUFFER_SIZE=keep bash results/continue-trial.sh "$FROM" "$TO.partial" > /dev/null   # the config as it ran
mv "$TO.partial" "$TO"   # whole or not at all
echo "$TO: continued from $FROM at $latest"
start=$(date +%s)
$CM train --resume "$TO" --steps "$STEPS" --no-progress
echo "${TO#$RESULTS/} from $latest to $STEPS $(( $(date +%s) - start )) s" >> "$RESULTS/wall-times.txt"
flock /tmp/clipmotion-grid-500k.lock bash results/commit-trial.sh \
  "$RESULTS: ${TO#$RESULTS/} continued to $STEPS samples" "$TO" "$RESULTS/wall-times.txt"
