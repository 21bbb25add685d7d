#!/usr/bin/env bash
# The report of results/grid-500k from the committed trials only (report.sh), and what every
# final agent does (label --policy RUN_DIR; needs the trials' git-ignored checkpoints, i.e. a
# rerun of run.sh; rows already in motion-fractions.md for the same samples are kept).
set -eu
cd "$(dirname "$0")/../.."
results/grid-500k/report.sh
runs=$(git ls-files results/grid-500k/runs | grep '/metrics\.csv$' | xargs -n1 dirname)
results/motion-fractions.sh results/grid-500k/motion-fractions.md $runs
