#!/usr/bin/env bash
# REPORT.md (+ plots), refresh.md, refresh.png and scoreboard.md (results/image-scoreboard.py, which reads
# results/image-gate too) of results/image-100k, from the *committed* trials
# only: a trial still running here has a partial metrics.csv and refresh.csv in the working tree,
# which the report must not read (tests/test_results_reports.py regenerates from git ls-files).
# Usage: results/image-100k/summarize.sh   (from anywhere; CLIPMOTION and PYTHON as in the other scripts)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
CM=${CLIPMOTION:-$ROOT/.venv/bin/clipmotion}
PY=${PYTHON:-$ROOT/.venv/bin/python}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$ROOT"
git archive HEAD results/image-100k | tar -x -C "$tmp"
(cd "$tmp" && "$CM" report results/image-100k --out results/image-100k \
  --split reward_options.refresh_steps,reward_options.refresh_capacity,reward_options.min_confidence,reward_options.refresh_confidence,reward_options.refresh_rehearse \
  && "$PY" results/image-100k/plot_refresh.py)
cp "$tmp"/results/image-100k/REPORT.md "$tmp"/results/image-100k/*.png "$tmp"/results/image-100k/refresh.md results/image-100k/
"$PY" results/image-scoreboard.py results/image-100k/scoreboard.md   # git ls-files: committed trials only
echo "wrote results/image-100k/REPORT.md, its plots, refresh.md, refresh.png and scoreboard.md from the committed trials"
