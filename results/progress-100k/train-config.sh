#!/usr/bin/env bash
# The --train JSON of results/progress-100k's trials with n-step N, printed (one place for
# run.sh and results/vision-agents/rebuild.sh, which reruns these agents into a scratch folder).
# Usage: results/progress-100k/train-config.sh N
set -eu
echo "{\"updates_per_episode\": 25, \"warmup_samples\": 5000, \"eval_episodes\": 10, \"agent\": {\"hidden_dim\": 128, \"std_decay_samples\": 100000, \"n_step\": $1}}"
