#!/usr/bin/env bash
# The main job on the built-in procedural world, with ORFD's three splits on different maps
# (ORFD layout, 320x180, Warthog ground truth): a training split of three drives on three maps
# (footprints only), a validation world (only to choose the checkpoint) and a testing world
# (the reported scores). Trains GFL4 from footprints alone for a bounded time (settings beyond
# the flags in scripts/demo.toml: L_ce weighted 5, 450-step epochs, the learning rate halved
# after the second and third, metric surface-normal targets), then scores `model_best` on the
# testing world beside the footprint-mask, geometry (Warthog slope limit) and row-only
# baselines, and draws four testing frames (RGB, footprint, prediction, ground truth) to
# eval/frames.png.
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

# split, map seeds (one drive each), frames per drive; every third 10 Hz pose is a frame, so
# 400 frames cover 180 m of driving. The training maps are the earlier single training map
# (seed 1) and the two of seeds 4-12 whose drives look up a slope most often (docs/world.md,
# "Which maps the splits drive"), so that training sees what the hilly testing map shows.
for spec in "training 1,9,10 $frames" "validation 2 $((frames / 3))" "testing 3 $frames"; do
  read -r split seeds count <<<"$spec"
  if [ ! -f "$out/world/$split.done" ]; then
    rm -rf "$out/world/Final_Dataset/$split" "$out/world/ORFD-custom/$split" "$out/world/world/$split"
    drive=0
    for seed in ${seeds//,/ }; do
      $ftfoot generate --seed "$seed" --drive "$drive" --layout orfd --platform warthog \
        --frames "$count" --frame-every 3 --width 320 --height 180 --split "$split" --out "$out/world"
      drive=$((drive + 1))
    done
    echo "$seeds" > "$out/world/$split.done"
  fi
done
# Two departures from the reference, both measured in docs/world.md and README.md (a third,
# the normal targets, is in scripts/demo.toml):
# - the world is hilly: footprints sit 1.25 m below each future pose (the ground actually
#   driven), not on the reference's flat plane below the current one, which leaves the ground
#   over crests;
# - validation and evaluation normalise each frame with its own batch-norm statistics, as
#   training with batch 1 does; the running statistics (the reference's) are scored beside.
$ftfoot train --config scripts/demo.toml --data "$out/world" --height 180 --width 320 --epochs 50 \
  --footprint-heights poses --frame-statistics --time-budget-min "$minutes" --out "$out/train"
$ftfoot eval --checkpoint "$out/train/model_best.safetensors" --split testing \
  --figure-frames 4 --out "$out/eval"
