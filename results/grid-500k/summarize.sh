#!/usr/bin/env bash
# The report of results/grid-500k from the committed trials only (a trial still running next
# to it has a metrics.csv too, but is not in git yet), and what every final agent does
# (label --policy RUN_DIR; needs the trials' git-ignored checkpoints, i.e. a rerun of run.sh).
set -eu
cd "$(dirname "$0")/../.."
CM=${CLIPMOTION:-.venv/bin/clipmotion}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
git ls-files results/grid-500k/runs | grep -E '/(config\.json|metrics\.csv)$' | while read -r f; do
  mkdir -p "$tmp/$(dirname "$f")" && cp "$f" "$tmp/$f"
done
root=$(pwd)
case $CM in /*) ;; *) CM=$root/$CM ;; esac
(cd "$tmp" && "$CM" report results/grid-500k/runs --out "$root/results/grid-500k")
runs=$(git ls-files results/grid-500k/runs | grep '/metrics\.csv$' | xargs -n1 dirname)
results/motion-fractions.sh results/grid-500k/motion-fractions.md $runs
