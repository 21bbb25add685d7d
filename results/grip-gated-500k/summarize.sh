#!/usr/bin/env bash
# The report of results/grip-gated-500k: grip_gated pick-place trials next to copies (config.json +
# metrics.csv) of results/grid-500k's plain motion-progress and default pick-place trials, the
# same agent, budget and seeds; then what every grip_gated final agent does (motion fractions
# and stage traces; they need the trials' git-ignored checkpoints).
set -eu
cd "$(dirname "$0")/../.."
CM=${CLIPMOTION:-.venv/bin/clipmotion}
PY=${PYTHON:-.venv/bin/python}
OUT=results/grip-gated-500k
for reward in motion-progress default; do
  for run in results/grid-500k/runs/pick-place-v3/$reward/seed*; do
    to=$OUT/baseline/runs/pick-place-v3/$reward/$(basename "$run")
    mkdir -p "$to" && cp "$run/config.json" "$run/metrics.csv" "$to/"
  done
done
"$CM" report $OUT --out $OUT --split reward_options.grip_gated --baseline default
results/motion-fractions.sh $OUT/motion-fractions.md $OUT/runs/*/*/seed*
PYTHONPATH=${PYTHONPATH:-src} "$PY" results/stage-trace.py $OUT/stage-trace.md $OUT/runs/*/*/seed*
PYTHONPATH=${PYTHONPATH:-src} "$PY" results/gripper-probe.py $OUT/gripper-probe.md $OUT/runs/*/*/seed*
