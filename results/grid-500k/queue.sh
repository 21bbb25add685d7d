#!/usr/bin/env bash
# A worker that takes trials off a shared queue file ("TASK REWARD SEED MINUTES" per line)
# and runs each with run.sh, unless its estimated MINUTES would end past $DEADLINE (epoch
# seconds): a trial that cannot finish is not started, and its line goes to QUEUE_FILE.skipped,
# so that what is still to run is QUEUE_FILE.skipped + QUEUE_FILE. Start one worker per core:
#   DEADLINE=$(date -d '+2 hours' +%s) nice -n 10 results/grid-500k/queue.sh QUEUE_FILE &
set -u
QUEUE=$1
DIR=$(cd "$(dirname "$0")" && pwd)
while :; do
  line=$(flock "$QUEUE.lock" sh -c 'head -n 1 "$1"; sed -i 1d "$1"' _ "$QUEUE")
  [ -z "$line" ] && exit 0
  set -- $line
  if [ -n "${DEADLINE:-}" ] && [ $(( $(date +%s) + ${4:-0} * 60 )) -gt "$DEADLINE" ]; then
    echo "skip $line: would end after the deadline"
    flock "$QUEUE.lock" sh -c 'echo "$2" >> "$1.skipped"' _ "$QUEUE" "$line"; continue
  fi
  echo "$(date +%T) start $1 $2 $3"
  "$DIR/run.sh" "$1" "$2" "$3" || echo "$(date +%T) FAILED $1 $2 $3"
  echo "$(date +%T) done $1 $2 $3"
done
