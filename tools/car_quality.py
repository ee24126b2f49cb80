#!/usr/bin/env python3
"""How the car policies under a directory drive, against issue 31's bars.

    python3 tools/car_quality.py RUNS_DIR [--episodes 50] [--llpm target/release/llpm]

For every run directory below RUNS_DIR (a `summary.json` of a car training and its
`policy.safetensors`), two evaluations: the run's own final one (from a random start speed,
`summary.json`'s `eval.driving`) and `llpm eval` from rest (`--set env.car.start_speed_mps=0`,
the run's `config.toml`, `--seed` the run's seed). Prints one line per run and, per row
(method and variant), the means over its runs and how many runs meet the bars:
normalized score >= 0.95, time to the end <= 1.1 x the expert's, throttle sign changes per
second <= the expert's + 0.25 (the expert's are 0 on every car config), both from rest and from
a random start speed. Standard library only.
"""

import argparse
import json
import os
import subprocess
import sys

BARS = {"score": 0.95, "ratio": 1.1, "sign_changes": 0.25}


def runs_below(root):
    for dirpath, _dirs, files in sorted(os.walk(root)):
        if "summary.json" in files and "policy.safetensors" in files:
            yield dirpath


def eval_from_rest(llpm, run, episodes, seed):
    out = subprocess.run(
        [
            llpm, "eval", "--config", os.path.join(run, "config.toml"),
            "--policy", os.path.join(run, "policy.safetensors"),
            "-n", str(episodes), "--seed", str(seed), "--json",
            "--set", "env.car.start_speed_mps=0",
        ],
        check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out)


def figures(score, driving):
    ratio = driving.get("time_to_end_ratio")
    return {
        "score": score,
        "ratio": ratio if ratio is not None else float("inf"),
        "reached": driving["reached_end"] / max(driving["drives"], 1),
        "sign_changes": driving["throttle_sign_changes_per_s"],
        "accel_limit": driving["accel_at_limit"],
        "lateral": driving["mean_abs_lateral_m"],
    }


def meets(f):
    return (f["score"] >= BARS["score"] and f["ratio"] <= BARS["ratio"]
            and f["sign_changes"] <= BARS["sign_changes"] and f["reached"] == 1.0)


def fmt(f):
    return (f"{f['score']:6.3f} {f['ratio']:6.3f} {100 * f['reached']:4.0f}% "
            f"{f['sign_changes']:6.3f} {100 * f['accel_limit']:5.1f}% {f['lateral']:.4f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("root")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--llpm", default="target/release/llpm")
    args = ap.parse_args()
    rows = {}
    head = "score  ratio  end   sign/s  acc@lim d_e/m"
    print(f"{'run':<58} | random start: {head} | from rest: {head}")
    for run in runs_below(args.root):
        with open(os.path.join(run, "summary.json")) as f:
            s = json.load(f)
        driving = s["eval"].get("driving")
        if s.get("env") != "car" or driving is None:
            continue
        with open(os.path.join(run, "config.toml")) as f:
            variant = next((line.split("=", 1)[1].strip().strip('"') for line in f
                            if line.startswith("variant =")), None)
        label = s["method"] + (f"+{variant}" if variant else "")
        random_start = figures(s["normalized_score"], driving)
        rest = eval_from_rest(args.llpm, run, args.episodes, s["seed"])
        from_rest = figures(rest["normalized_score"], rest["driving"])
        ok = meets(random_start) and meets(from_rest)
        print(f"{os.path.relpath(run, args.root):<58} | {fmt(random_start)} | {fmt(from_rest)}"
              f" {'meets' if ok else ''}")
        rows.setdefault(label, []).append((random_start, from_rest, ok))
    print()
    print(f"{'row':<24} runs meet | random start: {head} | from rest: {head}")
    for label, rs in rows.items():
        mean = lambda i: {k: sum(r[i][k] for r in rs) / len(rs) for k in rs[0][i]}
        print(f"{label:<24} {len(rs):4} {sum(r[2] for r in rs):4} | {fmt(mean(0))} | {fmt(mean(1))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
