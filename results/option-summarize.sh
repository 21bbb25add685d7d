#!/usr/bin/env bash
# The report of a folder of trials with one option (OUT/runs, made by option-trial.sh) next to
# copies (config.json + metrics.csv) of results/grid-500k's committed trials without it, of the same tasks,
# rewards (those in OUT/runs, and default), agent and seeds, split by the option's FIELD
# (reward_options.KEY or agent.KEY); then what every final agent of OUT/runs does (motion
# fractions, stage traces and the forced-close probe, from the trials' git-ignored checkpoints; a run
# without them keeps its row or section as committed).
# BASELINE is the report's label of the default reward's group: `default` where the default's runs
# have no such field (reward_options.KEY), `default (KEY=VALUE)` where they all have one (agent.KEY).
# Usage: results/option-summarize.sh OUT FIELD [BASELINE]
set -eu
OUT=$1; FIELD=$2; BASELINE=${3:-default}
cd "$(dirname "$0")/.."
CM=${CLIPMOTION:-.venv/bin/clipmotion}
PY=${PYTHON:-.venv/bin/python}
for task in $(ls "$OUT/runs"); do
  for reward in $( (ls "$OUT/runs/$task"; echo default) | sort -u); do
    # committed trials only: a grid trial still running beside this has a metrics.csv too
    for run in $(git ls-files "results/grid-500k/runs/$task/$reward/seed*/metrics.csv" | xargs -r -n1 dirname); do
      to=$OUT/baseline/runs/$task/$reward/$(basename "$run")
      mkdir -p "$to" && cp "$run/config.json" "$run/metrics.csv" "$to/"
    done
  done
done
"$CM" report "$OUT" --out "$OUT" --split "$FIELD" --baseline "$BASELINE"
results/motion-fractions.sh "$OUT/motion-fractions.md" "$OUT"/runs/*/*/seed*
PYTHONPATH=${PYTHONPATH:-src} "$PY" results/stage-trace.py "$OUT/stage-trace.md" "$OUT"/runs/*/*/seed*
PYTHONPATH=${PYTHONPATH:-src} "$PY" results/gripper-probe.py "$OUT/gripper-probe.md" "$OUT"/runs/*/*/seed*
