#!/usr/bin/env bash
# Records tests/golden/x86_64-avx2 on any x86-64 machine with AVX2 and FMA, an AVX-512 one
# included. A run's floats depend only on which matrix-product kernels faer 0.24 picks at run
# time (AVX-512 if the CPU has avx512f, else AVX2 with FMA); this builds llpm in a scratch copy
# of the working tree whose faer skips its AVX-512 branch (that one `if` of
# faer/src/linalg/matmul/mod.rs is patched to false, through [patch.crates-io]), runs the
# golden cases there with LLPM_RECORD_GOLDEN=1, and copies the recordings back.
#
#   tools/record_golden_avx2.sh [WORK_DIR]     # default /var/tmp/llpm-golden-avx2 (kept warm)
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-/var/tmp/llpm-golden-avx2}
faer=$(find "${CARGO_HOME:-$HOME/.cargo}/registry/src" -maxdepth 2 -type d -name 'faer-0.24.4' | head -1)
if [ -z "$faer" ]; then
    (cd "$repo" && cargo fetch --quiet)
    faer=$(find "${CARGO_HOME:-$HOME/.cargo}/registry/src" -maxdepth 2 -type d -name 'faer-0.24.4' | head -1)
fi
mkdir -p "$work"
rm -rf "$work/faer" "$work/src"
cp -r "$faer" "$work/faer"
python3 - "$work/faer/src/linalg/matmul/mod.rs" <<'PY'
import re, sys
path = sys.argv[1]
text = open(path).read()
pattern = re.compile(r'if std::arch::is_x86_feature_detected!\(\s*"avx512f"\s*\)')
text, n = pattern.subn('if false', text)
if n != 1:
    sys.exit(f"{path}: expected one AVX-512 dispatch branch, found {n}")
open(path, "w").write(text)
PY
mkdir -p "$work/src"
tar -C "$repo" --exclude=./target --exclude=./.git --exclude=./runs -cf - . | tar -xf - -C "$work/src"
printf '\n[patch.crates-io]\nfaer = { path = "%s" }\n' "$work/faer" >> "$work/src/Cargo.toml"
cd "$work/src"
# The recording run fails by design (a recording never passes as a comparison).
CARGO_TARGET_DIR="$work/target" LLPM_RECORD_GOLDEN=1 LLPM_GOLDEN_FAMILY=x86_64-avx2 \
    cargo test --release --test golden 2>&1 | grep -E "recorded|error" || true
for case in "$work"/src/tests/golden/x86_64-avx2/*/; do
    test -s "$case/metrics.csv" -a -s "$case/policy.safetensors" || { echo "missing in $case"; exit 1; }
done
rm -rf "$repo/tests/golden/x86_64-avx2"
cp -r "$work/src/tests/golden/x86_64-avx2" "$repo/tests/golden/"
echo "recorded $(ls "$repo/tests/golden/x86_64-avx2" | wc -l) cases into $repo/tests/golden/x86_64-avx2"
