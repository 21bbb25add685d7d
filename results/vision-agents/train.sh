#!/bin/bash
# Models trained on the real-agent datasets (collect.sh), checked on agents they never saw.
#
# Per task: the CLIP-Motion pair model (`finetune`) and the ZSRM goal classifier
# (`finetune-zsrm`), `small` config, 64 px corner2, RANDOMLY INITIALISED (no pretrained
# weights can be downloaded here), 6 epochs of 18K pairs (the 180 training episodes of the
# 90/10 episode split), bf16 autocast on the CPU, 1 thread. Then `eval-model` on the 20
# held-out episodes of the split *and* on the held-out agent episodes
# (datasets/agents-heldout/<task>): metrics.json per model under
# results/vision-agents/<task>/<model>-eval/. Checkpoints go to models/agents/<task>/
# (ignored: 33 MB each; rerun to rebuild, ~8 min per model on a quiet core).
#
# PRECISION=fp32 trains without autocast (on a CPU without AMX or AVX512-BF16, where bf16 is
# slower than fp32: BENCHMARKS.md); KINDS="motion" or "zsrm" trains one of the two models.
#
# Usage: [PRECISION=fp32] [KINDS=...] bash results/vision-agents/train.sh [CLIPMOTION] [TASK...]
set -euo pipefail
CM=${1:-clipmotion}; shift || true
TASKS=${*:-pick-place-v3 drawer-open-v3 plate-slide-side-v3 push-back-v3 button-press-v3 window-close-v3}
for task in $TASKS; do
  mkdir -p "models/agents/$task" "results/vision-agents/$task"
  for kind in ${KINDS:-motion zsrm}; do
    cmd=finetune; [ $kind = zsrm ] && cmd=finetune-zsrm
    name=motion-image; [ $kind = zsrm ] && name=zsrm
    ckpt="models/agents/$task/$name.safetensors"
    resume=""; [ -f "$ckpt.resume.pt" ] && resume=--resume
    echo "== $task $name"
    $CM $cmd --task "$task" --data "datasets/agents/$task" --out "$ckpt" --config small --pretrained none \
      --epochs 6 --batch-size 64 --precision "${PRECISION:-bf16}" --threads 1 --no-progress $resume \
      2>&1 | tee "results/vision-agents/$task/$name-train.log"
    $CM eval-model --model "$ckpt" --data "datasets/agents/$task" --agent-data "datasets/agents-heldout/$task" \
      --out-dir "results/vision-agents/$task/$name-eval"
  done
done
