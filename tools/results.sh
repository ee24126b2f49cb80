#!/usr/bin/env bash
# Reproduces docs/results.md: every method on every env, 10 expert trajectories, seeds 0-2,
# each with the step budget below, then tools/results_table.py aggregates the summaries.
# Usage: bash tools/results.sh [RUNS_DIR]   (default runs/results; ~1 hour on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/results}"
cargo build --release --quiet
declare -A budget=(
  [car]=300000 [acrobot]=300000 [quadrotor]=300000
  [hopper-standing]=1000000 [walker-standing]=1000000
)
envs=(${ENVS:-car acrobot quadrotor hopper-standing walker-standing})
methods=(${METHODS:-llpm llpm-paper gaifo quadratic lyap-risk true-reward})
seeds=(${SEEDS:-0 1 2})
for env in "${envs[@]}"; do
  for method in "${methods[@]}"; do
    for seed in "${seeds[@]}"; do
      dir="$out/$env/$method/seed$seed"
      if [ -f "$dir/summary.json" ]; then continue; fi
      mkdir -p "$dir"
      if ./target/release/llpm train --env "$env" --method "$method" --trajectories 10 \
          --steps "${budget[$env]}" --seed "$seed" --run-dir "$dir" >"$dir/stdout.txt" 2>"$dir/stderr.txt"; then
        tail -n 1 "$dir/stdout.txt"
      else
        echo "$env $method seed $seed: FAILED: $(tail -n 1 "$dir/stderr.txt")" | tee "$dir/failed.txt"
      fi
    done
  done
done
python3 tools/results_table.py "$out"
