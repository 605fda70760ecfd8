#!/usr/bin/env bash
# The main job on the built-in procedural world: generate a training world and a held-out
# validation world (ORFD layout, 320x180), train GFL4 from footprints alone for a bounded time,
# then score it against the world's ground truth with the footprint and geometry baselines.
# Usage: bash scripts/demo.sh [OUT_DIR] [TRAIN_MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/demo}"
minutes="${2:-10}"
profile="${PROFILE:-release}"   # PROFILE=test reuses the test build's artifacts
frames="${FRAMES:-400}"
cargo build --profile "$profile" -p ftfoot --bin ftfoot
dir=$([ "$profile" = release ] && echo release || echo debug)
ftfoot="target/$dir/ftfoot"

if [ ! -d "$out/world/Final_Dataset/training" ]; then
  $ftfoot generate --seed 1 --layout orfd --platform warthog --frames "$frames" \
    --width 320 --height 180 --split training --out "$out/world"
fi
if [ ! -d "$out/world/Final_Dataset/validation" ]; then
  $ftfoot generate --seed 2 --layout orfd --platform warthog --frames $((frames / 3)) \
    --width 320 --height 180 --split validation --out "$out/world"
fi
$ftfoot train --data "$out/world" --height 180 --width 320 --epochs 50 \
  --time-budget-min "$minutes" --out "$out/train"
$ftfoot eval --checkpoint "$out/train/model_best.safetensors" --split validation \
  --out "$out/eval"
