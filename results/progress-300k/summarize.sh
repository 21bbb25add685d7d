#!/usr/bin/env bash
# The report of results/progress-300k, and what every final agent does (label --policy RUN_DIR).
# The report regenerates from the committed config.json + metrics.csv; the motion fractions
# need the trials' checkpoints (git-ignored), i.e. a rerun of run.sh.
set -eu
cd "$(dirname "$0")/../.."
CM=${CLIPMOTION:-.venv/bin/clipmotion}
"$CM" report results/progress-300k/runs --out results/progress-300k
results/motion-fractions.sh results/progress-300k/motion-fractions.md results/progress-300k/runs/*/*/seed*
