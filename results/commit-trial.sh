#!/usr/bin/env bash
# Commit the config.json, metrics.csv, grid.json (and wall-times.txt) under OUT that git does
# not have yet or that changed, with MESSAGE; retried, since trials on both cores commit too.
# Usage: results/commit-trial.sh OUT MESSAGE
set -u
OUT=$1; MESSAGE=$2
files=$(git ls-files --others --modified --exclude-standard "$OUT" | grep -E '(config\.json|metrics\.csv|grid\.json|wall-times\.txt)$')
[ -z "$files" ] && exit 0
for i in 1 2 3 4 5; do
  git add $files && git commit -q -m "$MESSAGE" -- $files && exit 0
  sleep 3
done
echo "could not commit $files" >&2
exit 1
