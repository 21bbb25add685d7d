#!/usr/bin/env bash
# The report of results/crm-100k (CRM next to the baseline copies), and what every CRM agent does.
set -eu
cd "$(dirname "$0")/../.."
CM=${CLIPMOTION:-.venv/bin/clipmotion}
"$CM" report results/crm-100k --out results/crm-100k --split counterfactual_stages \
  --baseline "default (counterfactual_stages=False)"
results/motion-fractions.sh results/crm-100k/motion-fractions.md results/crm-100k/runs/*/*/seed*
