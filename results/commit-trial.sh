#!/usr/bin/env bash
# Commit one finished trial: the config.json, metrics.csv, grid.json and wall-times.txt found
# under the given paths (the trial's run folder, its grid folder's files) that git does not
# have yet or that changed, with MESSAGE; retried, since trials on both cores commit too.
# Only the given paths: a trial still running next to it is not swept in half-done.
# Usage: results/commit-trial.sh MESSAGE PATH...
set -u
MESSAGE=$1; shift
files=$(git ls-files --others --modified --exclude-standard -- "$@" | grep -E '(config\.json|metrics\.csv|grid\.json|wall-times\.txt|refresh\.csv)$')
[ -z "$files" ] && exit 0
for i in 1 2 3 4 5; do
  git add $files && git commit -q -m "$MESSAGE" -- $files && exit 0
  sleep 3
done
echo "could not commit $files" >&2
exit 1
