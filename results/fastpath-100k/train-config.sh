#!/usr/bin/env bash
# The --train JSON of results/fastpath-100k's trials of VARIANT, printed (one place for run.sh and
# results/vision-agents/rebuild.sh, which reruns these agents into a scratch folder): the
# progress-100k agent (hidden 128, 25 updates per episode, n_step 3) with VARIANT's fast path.
# Usage: results/fastpath-100k/train-config.sh VARIANT   (fp32 or bf16-compiled)
set -eu
case $1 in
  fp32) FAST='"precision": "fp32", "compile": false' ;;
  bf16-compiled) FAST='"precision": "bf16", "compile": true' ;;
  *) echo "unknown variant $1 (fp32, bf16-compiled)" >&2; exit 2 ;;
esac
echo "{\"updates_per_episode\": 25, \"warmup_samples\": 5000, \"eval_episodes\": 10, \"agent\": {\"hidden_dim\": 128, \"std_decay_samples\": 100000, \"n_step\": 3, $FAST}}"
