#!/bin/bash
# One image-reward trial at 100K samples, the agent of results/progress-100k (hidden 128,
# 25 updates per 100-step episode, n-step 3, evaluation every 10K samples, 10 episodes at
# the 500-step horizon), on a model of results/vision-agents (models/agents/<task>/, rebuilt
# by results/vision-agents/train.sh). The reward measures itself on the agent's own
# transitions every 10K samples (refresh_every=10000, log RUN_DIR/refresh.csv) unless the arm says otherwise:
#   ARM=measure  refresh_steps=0: measured, never fine-tuned (the paper's method)
#   ARM=refresh  refresh_steps=100 at lr 1e-4: then fine-tuned on them (on-policy refresh)
#   ARM=refresh-pool  ARM=refresh with a pool of every agent transition (refresh_capacity=100000, the
#                  whole run) in place of the newest 20K: the same fine-tuning steps, nothing forgotten
#   ARM=rehearse ARM=refresh with half of every fine-tuning batch from the model's own training split
#                  (refresh_rehearse=0.5, refresh_rehearse_data=datasets/agents/TASK): the motions the agent no
#                  longer shows stay in the batches, so the refreshed model cannot forget them
#   ARM=refresh-often  ARM=refresh five times as often with a fifth of the steps (refresh_every=2000,
#                  refresh_steps=20): the same 1000 fine-tuning steps per 100K, the model 2K samples behind
#                  the agent in place of 10K
#   ARM=confident  ARM=measure with min_confidence=P: a pair the model is less sure of than P is unwanted
#                  (pays 0); P is the one eval-model chose on the model's validation split
#                  (results/vision-agents/TASK/confident-motion-image-eval/metrics.json)
#   ARM=confident-refresh  ARM=refresh with the same min_confidence
#   ARM=adaptive-refresh  ARM=confident-refresh with refresh_confidence=true: the first window is paid
#                  with that P, every later one with the P chosen at the refresh before it (on the held-out
#                  fifth of the window, re-scored by the fine-tuned model)
#   ARM=stages     REWARD=motion-image-progress (the motion model's stage tracker, each stage paid once, the
#                  goal calls per step) on the motion-image model, with ARM=confident's min_confidence, measured
#                  (refresh_steps=0) and never fine-tuned (the reward does not fine-tune)
#   ARM=potential  ARM=stages with the one-frame image potential (potential=models/agents/TASK/potential.safetensors,
#                  results/vision-agents/potential.sh): Phi(o, k) = k + psi-hat_k(o), the within-stage term read
#                  from the frame
#   ARM=stages-next, ARM=potential-next  ARM=stages, ARM=potential with advance=next: the stage moves one at a
#                  time (k+1 only on a pair the model calls motion k+1), not to the running maximum of the labels
#   ARM=gate-next  ARM=potential-next with gate=[tau_0..tau_n-1]: the stage leaves k only where psi-hat_k(o') >= tau_k
#                  as well, and the goal pays only where psi-hat_n(o') >= tau_n-1; the thresholds are where real
#                  motions begin (results/image-gate/TASK-gate.json's first entry, from results/image-gate/calibrate.py,
#                  or else the potential's own metrics' "gate", which train-potential writes)
#   ARM=gate-next-refresh  ARM=gate-next with ARM=refresh's fine-tuning (refresh_steps=100 at lr 1e-4 every 10K
#                  samples): the motion model whose calls move the stage is fine-tuned on the agent's own
#                  transitions, labelled by the state labeller; the evaluator tracks the stage with those weights
#   ARM=gate-confirm  ARM=gate-next with confirm=CONFIRM (default 5): the stage moves only on the CONFIRM-th pair
#                  in a row that the gated rule would move it on (results/image-gate/offline-push-back.md)
#   ARM=gate-confirm-refresh  ARM=gate-confirm with ARM=gate-next-refresh's fine-tuning of the motion model
#   ARM=gate-confirmM, ARM=gate-confirmM-refresh (M a digit 1-9, e.g. gate-confirm3-refresh)  the same arms with
#                  confirm=M, in their own folder
#   ARM=<potential or gate arm>-pairs (e.g. gate-confirm-pairs)  that arm on the potential trained with the step term
#                  (models/agents/TASK/potential-pairs.safetensors, results/vision-agents/potential.sh with
#                  PAIR_WEIGHT), its gate the one that training wrote (results/vision-agents/TASK/potential-pairs-metrics.json)
#   ARM=<potential or gate arm>[-pairs]-psi (e.g. gate-confirm3-refresh-pairs-psi)  that arm with psi-hat refreshed
#                  too: at each refresh (every 10K samples) psi-hat is measured on the window's frames against their
#                  states' psi, then takes 100 steps at lr 1e-4 on a pool of the agent's pairs (potential_refresh_steps,
#                  vision/potential_refresh.py; log RUN_DIR/potential-refresh.csv)
# STEPS (default 100000) sets the budget, EVAL_EVERY (default 10000) how often the agent is evaluated,
# RESULTS (default results/image-100k) the folder the run folders and wall-times.txt go under.
# The finished trial's config.json, metrics.csv and refresh.csv are committed.
#
# Usage: bash results/image-100k/run.sh CLIPMOTION TASK REWARD ARM [SEED]
set -euo pipefail
CM=$1 TASK=$2 REWARD=$3 ARM=$4 SEED=${5:-0}
PSI=potential BASE=$ARM PSI_TUNE=""   # BASE: the arm without its suffixes, PSI: the potential it reads
case $BASE in potential*-psi|gate-*-psi)   # PSI_TUNE: psi-hat fine-tuned on the agent's own frames
  BASE=${BASE%-psi} PSI_TUNE="--reward-option potential_refresh_steps=100 --reward-option potential_refresh_lr=1e-4" ;;
esac
case $BASE in potential*-pairs|gate-*-pairs) PSI=potential-pairs BASE=${BASE%-pairs} ;; esac
FINETUNE="--reward-option refresh_steps=100 --reward-option refresh_lr=1e-4"   # ARM=refresh's fine-tuning
case $BASE in
  measure) OPTS="--reward-option refresh_steps=0" ;;
  refresh) OPTS=$FINETUNE ;;
  rehearse) OPTS="$FINETUNE --reward-option refresh_rehearse=0.5 --reward-option refresh_rehearse_data=datasets/agents/$TASK" ;;
  refresh-pool) OPTS="$FINETUNE --reward-option refresh_capacity=100000" ;;
  refresh-often) OPTS="--reward-option refresh_steps=20 --reward-option refresh_lr=1e-4" EVERY=2000 ;;
  confident|confident-refresh|adaptive-refresh|stages|potential|stages-next|potential-next|gate-next|gate-next-refresh|gate-confirm|gate-confirm-refresh|gate-confirm[1-9]|gate-confirm[1-9]-refresh)
    # the rest are built from parts: the confidence threshold, then the stage tracker's rule, then the fine-tuning
    CHOSEN=results/vision-agents/$TASK/confident-motion-image-eval/metrics.json
    P=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["min_confidence"]["value"])' "$CHOSEN")
    OPTS="--reward-option min_confidence=$P"
    case $BASE in potential*|gate-*) OPTS="$OPTS --reward-option potential=models/agents/$TASK/$PSI.safetensors" ;; esac
    case $BASE in *-next|*-next-refresh|gate-*) OPTS="$OPTS --reward-option advance=next" ;; esac
    case $BASE in gate-*)
      # a committed calibration (results/image-gate/calibrate.py, made on the plain potential) first, else the
      # gate that the potential's own training wrote (potential.sh's committed copy of its metrics)
      CALIBRATED="" OWN=results/vision-agents/$TASK/$PSI-metrics.json
      [ "$PSI" = potential ] && CALIBRATED=results/image-gate/$TASK-gate.json
      GATE=$(python3 -c 'import json, os, sys
calibrated, own = sys.argv[1:]
g = json.load(open(calibrated))["gates"][0] if os.path.exists(calibrated) else json.load(open(own))["gate"]
print(json.dumps(g["thresholds"], separators=(",", ":")))' "$CALIBRATED" "$OWN")
      OPTS="$OPTS --reward-option gate=$GATE" ;;
    esac
    M=${BASE#gate-confirm}; M=${M%-refresh}   # the M of ARM=gate-confirmM[-refresh]
    case $BASE in gate-confirm*) OPTS="$OPTS --reward-option confirm=${M:-${CONFIRM:-5}}" ;; esac
    case $BASE in *-refresh) OPTS="$OPTS $FINETUNE" ;; *) OPTS="$OPTS --reward-option refresh_steps=0" ;; esac
    [ "$BASE" = adaptive-refresh ] && OPTS="$OPTS --reward-option refresh_confidence=true" ;;
  *) echo "ARM must be measure, refresh, rehearse, refresh-pool, refresh-often, confident, confident-refresh, adaptive-refresh, stages, potential, stages-next, potential-next, gate-next, gate-next-refresh, gate-confirm, gate-confirm-refresh, gate-confirmM or gate-confirmM-refresh (M in 1-9), a potential or gate arm with -pairs and/or -psi, got $ARM" >&2; exit 2 ;;
esac
OPTS="$OPTS $PSI_TUNE"
if case $BASE in stages*|potential*|gate*) true ;; *) false ;; esac && [ "$REWARD" != motion-image-progress ]; then
  echo "ARM=$ARM is the motion-image-progress reward's arm, got REWARD=$REWARD" >&2; exit 2
fi
MODEL=${REWARD/motion-image-progress/motion-image}   # it scores with the motion-image model
STEPS=${STEPS:-100000}
RESULTS=${RESULTS:-results/image-100k}
OUT=$RESULTS/$ARM/runs/$TASK/$REWARD/seed$SEED
start=$(date +%s)
$CM train --task "$TASK" --reward "$REWARD" --reward-option "model=models/agents/$TASK/$MODEL.safetensors" \
  --reward-option refresh_every=${EVERY:-10000} $OPTS --steps "$STEPS" --seed "$SEED" --eval-every "${EVAL_EVERY:-10000}" \
  --eval-episodes 10 --updates-per-episode 25 --warmup 5000 \
  --agent hidden_dim=128 --agent std_decay_samples=100000 --agent n_step=3 --out "$OUT" --no-progress
echo "$TASK $REWARD $ARM seed$SEED $(( $(date +%s) - start )) s" >> "$RESULTS/wall-times.txt"
flock /tmp/clipmotion-grid-500k.lock bash results/commit-trial.sh "$RESULTS: $TASK $REWARD $ARM seed $SEED ($STEPS samples)" "$OUT" "$RESULTS/wall-times.txt"
