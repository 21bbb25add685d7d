#!/usr/bin/env bash
# REPORT.md and its plots of results/grid-500k from the committed trials only (a trial still
# running next to it has a metrics.csv too, but is not in git yet). With --commit, also
# commits them, so that main's REPORT.md always matches main's trials (tests/test_results_reports.py).
# Usage: results/grid-500k/report.sh [--commit]
set -eu
cd "$(dirname "$0")/../.."
CM=${CLIPMOTION:-.venv/bin/clipmotion}
root=$(pwd)
case $CM in /*) ;; *) CM=$root/$CM ;; esac
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
git ls-files results/grid-500k/runs | grep -E '/(config\.json|metrics\.csv)$' | while read -r f; do
  mkdir -p "$tmp/$(dirname "$f")" && cp "$f" "$tmp/$f"
done
(cd "$tmp" && "$CM" report results/grid-500k/runs --out "$root/results/grid-500k")
if [ "${1:-}" = --commit ]; then
  files="results/grid-500k/REPORT.md results/grid-500k/success_curves.png results/grid-500k/aggregate_iqm.png results/grid-500k/performance_profiles.png"
  git add $files && { git diff --cached --quiet -- $files || git commit -q -m "results/grid-500k: REPORT.md and plots from the committed trials" -- $files; }
fi
