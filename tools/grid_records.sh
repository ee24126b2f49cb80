#!/usr/bin/env bash
# The record of a grid, small enough to keep in git: from every run directory under SRC
# (one holding summary.json or failed.txt) the files `llpm report` reads — config.toml,
# summary.json, failed.txt, certify/certify.json, and of metrics.csv the columns env_steps, wall_s and
# normalized_score (every row: Fig. 3 and the steps to 0.85 read them) — copied to the same
# place under DST; for the cells
# Fig. 1(b) draws (llpm, the largest k, the lowest seed of each env) also the fitted V and
# the expert's observations. Policies, checkpoints and logs stay behind.
#
#   tools/grid_records.sh runs/paper experiments/records/paper
#   llpm report experiments/records/paper          # the report from the record alone
#   cp -r experiments/records/paper/. runs/paper   # a grid resumes from it: llpm experiment
#                                                  # skips a cell whose summary.json and
#                                                  # config.toml match, and reruns the rest
set -euo pipefail
if [ $# -ne 2 ]; then
    echo "usage: $0 SRC DST (SRC: an llpm experiment --out directory)" >&2
    exit 2
fi
src=${1%/}
dst=${2%/}
[ -d "$src" ] || { echo "$0: $src is not a directory" >&2; exit 2; }
copied=0
while IFS= read -r -d '' run; do
    rel=${run#"$src"/}
    case "$rel" in report|report/*) continue ;; esac
    mkdir -p "$dst/$rel"
    if [ -f "$run/metrics.csv" ]; then
        awk -F, -v OFS=, 'NR == 1 { for (i = 1; i <= NF; i++) c[$i] = i
                                    if (!c["env_steps"] || !c["wall_s"] || !c["normalized_score"]) {
                                        print FILENAME ": not llpm train'"'"'s metrics.csv" > "/dev/stderr"; exit 1 } }
                          { print $c["env_steps"], $c["wall_s"], $c["normalized_score"] }' \
            "$run/metrics.csv" > "$dst/$rel/metrics.csv.tmp"
        mv -f "$dst/$rel/metrics.csv.tmp" "$dst/$rel/metrics.csv"
    fi
    for f in config.toml summary.json failed.txt certify/certify.json; do
        if [ -f "$run/$f" ]; then
            mkdir -p "$(dirname "$dst/$rel/$f")"
            cp "$run/$f" "$dst/$rel/$f.tmp" && mv -f "$dst/$rel/$f.tmp" "$dst/$rel/$f"
        fi
    done
    # A failed run that later finished leaves no failed.txt behind in the record either.
    if [ -f "$run/summary.json" ]; then rm -f "$dst/$rel/failed.txt"; fi
    copied=$((copied + 1))
done < <(find "$src" \( -name summary.json -o -name failed.txt \) -printf '%h\0' | sort -zu)
# Fig. 1(b)'s cells: the llpm row's largest k and lowest seed per env that finished.
for envdir in "$src"/*/; do
    [ -d "$envdir/llpm" ] || continue
    pick=$(find "$envdir/llpm" -mindepth 3 -maxdepth 3 -name summary.json -printf '%h\n' |
        sed -E 's#.*/k([0-9]+)/seed([0-9]+)$#\1 \2 &#' | sort -k1,1nr -k2,2n | head -1 |
        cut -d' ' -f3-)
    [ -n "$pick" ] || continue
    rel=${pick#"$src"/}
    for f in proxy.safetensors expert/observations.npz; do
        if [ -f "$pick/$f" ]; then
            mkdir -p "$(dirname "$dst/$rel/$f")"
            cp "$pick/$f" "$dst/$rel/$f.tmp" && mv -f "$dst/$rel/$f.tmp" "$dst/$rel/$f"
        fi
    done
done
echo "$0: the record of $copied run(s) of $src is in $dst"
