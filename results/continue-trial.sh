#!/usr/bin/env bash
# Copy a finished trial FROM into a new run folder TO so that a grid with a larger --steps
# continues it there: its metrics.csv (and an image reward's refresh.csv), its config.json with
# buffer_size BUFFER_SIZE (default 100000, the replay window of results/progress-300k and
# results/grid-500k: the newest 100K transitions; BUFFER_SIZE=keep copies the config as it is),
# and its last checkpoint. Run from the repository root.
# Usage: [BUFFER_SIZE=N|keep] results/continue-trial.sh FROM TO
set -eu
from=$1; to=$2
PY=${PYTHON:-.venv/bin/python}
latest=$(cat "$from/checkpoints/latest")
mkdir -p "$to/checkpoints"
cp "$from/metrics.csv" "$to/"
if [ -f "$from/refresh.csv" ]; then cp "$from/refresh.csv" "$to/"; fi
if [ "${BUFFER_SIZE:-100000}" = keep ]; then
  cp "$from/config.json" "$to/"
else
  "$PY" -c 'import json, sys; c = json.load(open(sys.argv[1])); c["buffer_size"] = int(sys.argv[3]); json.dump(c, open(sys.argv[2], "w"), indent=1)' \
    "$from/config.json" "$to/config.json" "${BUFFER_SIZE:-100000}"
fi
cp -r "$from/checkpoints/$latest" "$to/checkpoints/"
cp "$from/checkpoints/latest" "$to/checkpoints/"
echo "$to: continued from $from at $latest"
