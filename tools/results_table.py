#!/usr/bin/env python3
"""Aggregates the runs of tools/results.sh into a markdown table (env x method)."""
import json, os, statistics, sys

root = sys.argv[1]
envs = ["car", "acrobot", "quadrotor", "hopper-standing", "walker-standing"]
methods = ["llpm", "llpm-paper", "gaifo", "quadratic", "lyap-risk", "true-reward"]
print("| env | method | normalized score, mean (per seed) | episode length | env steps | wall s / run |")
print("|---|---|---|---|---|---|")
for env in envs:
    for method in methods:
        d = os.path.join(root, env, method)
        if not os.path.isdir(d):
            continue
        scores, lengths, steps, walls, cells = [], [], None, [], []
        for seed in sorted(os.listdir(d)):
            summary = os.path.join(d, seed, "summary.json")
            if os.path.exists(summary):
                s = json.load(open(summary))
                scores.append(s["normalized_score"])
                lengths.append(s["eval"]["length"]["mean"])
                steps = s["env_steps"]
                walls.append(s["train_seconds"])
                cells.append(f"{s['normalized_score']:.2f}")
            elif os.path.exists(os.path.join(d, seed, "failed.txt")):
                scores.append(0.0)
                cells.append("fit failed")
        if not cells:
            continue
        mean = statistics.mean(scores)
        length = f"{statistics.mean(lengths):.0f}" if lengths else "-"
        wall = f"{statistics.mean(walls):.0f}" if walls else "-"
        print(f"| {env} | {method} | **{mean:.2f}** ({', '.join(cells)}) | {length} | {steps or '-'} | {wall} |")
