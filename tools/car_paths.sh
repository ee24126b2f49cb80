#!/usr/bin/env bash
# The paper's hardware figure (Fig. 4) and its table, reproducibly: trains LLPM, GAIfO,
# quadratic and Lyapunov-risk policies on the car with the hardware parameters (path I), on
# seeds no choice was tuned on (100-102), then drives each along target paths I and II in the
# car runtime's sim backend with the sim-to-real gap (delay, biases, sensor noise).
#   tools/car_paths.sh [OUT_DIR]      (default runs/car-paths; ~2 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/car-paths}
cargo build --release --quiet
llpm=target/release/llpm
policies=()
for method in llpm gaifo quadratic lyap-risk; do
  for seed in 100 101 102; do
    run="$out/$method-seed$seed"
    if [ ! -f "$run/policy.safetensors" ]; then
      "$llpm" train --config configs/car-hardware.toml --method "$method" --seed "$seed" \
        --run-dir "$run" 2>/dev/null | tail -n 1
    fi
    policies+=(--policy "$method=$run/policy.safetensors")
  done
done
"$llpm" report car-paths --config configs/car-hardware.toml "${policies[@]}" --drives 3 \
  --seed 100 --out "$out/report" 2>/dev/null
