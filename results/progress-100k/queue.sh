#!/usr/bin/env bash
# A worker of a shared job list: pops the first line of JOBS (under a lock) and runs
# `run.sh <line>` until the list is empty. Start one worker per core.
set -u
HERE=$(cd "$(dirname "$0")" && pwd)
JOBS=${1:-$HERE/jobs.txt}
while true; do
  job=$(flock "$JOBS.lock" bash -c "head -n 1 '$JOBS'; sed -i '1d' '$JOBS'")
  [ -z "$job" ] && break
  eval "\"$HERE/run.sh\" $job"
done
