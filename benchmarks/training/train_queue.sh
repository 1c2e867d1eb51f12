#!/usr/bin/env bash
# Train configs one after another, each in training/<config stem>/, resuming a run that was
# interrupted and skipping one that finished (it has model.safetensors). Run from the repo root:
#   benchmarks/training/train_queue.sh configs/experiments/fast-20min.toml configs/experiments/minires-20min.toml
# One run at a time: the budgets are wall-clock minutes on the whole (2-core) machine.
# OUT_ROOT=training/families puts the runs in another folder.
set -euo pipefail
root=${OUT_ROOT:-training}
for cfg in "$@"; do
  name=$(basename "$cfg" .toml)
  out="$root/$name"
  if [[ -f "$out/model.safetensors" ]]; then echo "$name: done"; continue; fi
  if [[ -f "$out/ckpt/latest.json" ]]; then resume=(--resume); else resume=(); fi
  echo "$name: training ($(date -u +%H:%M:%S))"
  .venv/bin/shadowpose train --config "$cfg" --out "$out" "${resume[@]}"
done
