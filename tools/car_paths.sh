#!/usr/bin/env bash
# The paper's hardware figure (Fig. 4) and its table, reproduced in simulation: the four
# methods (LLPM, GAIfO with its tuned settings, quadratic V, Lyapunov risk) trained on the
# robot car's path I (configs/car-hardware.toml) on the held-out seeds 100-104
# (experiments/car-hardware.toml), then each policy driven from rest along target paths I and
# II in the car runtime's sim backend, with the sim-to-real gap (delay, biases, sensor noise)
# and without it. No real car is involved.
#   tools/car_paths.sh [OUT_DIR]      (default runs/car-paths; ~15 min on 2 cores)
# OUT_DIR/train: the grid's runs; OUT_DIR/gap and OUT_DIR/no-gap: car_paths.{png,md,json}.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/car-paths}
cargo build --release --quiet
llpm=target/release/llpm
"$llpm" experiment experiments/car-hardware.toml --out "$out/train" 2>/dev/null | tail -n 1
policies=()
for method in llpm gaifo quadratic lyap-risk; do
  for seed in 100 101 102 103 104; do
    policies+=(--policy "$method=$out/train/car/$method/k10/seed$seed/policy.safetensors")
  done
done
for gap in gap no-gap; do
  flags=()
  if [ "$gap" = no-gap ]; then flags=(--no-gap); fi
  "$llpm" report car-paths --config configs/car-hardware.toml "${policies[@]}" --drives 2 \
    --seed 100 "${flags[@]}" --out "$out/$gap" 2>/dev/null
done
