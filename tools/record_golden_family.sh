#!/usr/bin/env bash
# Records (or, with --check, compares) the golden runs of another x86-64 SIMD family than this
# CPU's, on any x86-64 Linux machine: tests/golden/FAMILY, where FAMILY is
#   x86_64-avx2      AVX2 and FMA, no AVX-512 (built for x86-64-v3, run under qemu -cpu Haswell)
#   x86_64-portable  neither (built for baseline x86-64, run under qemu -cpu Nehalem)
# qemu-user (Debian package qemu-user) runs the build with a CPUID that lacks the newer
# instructions, so faer picks the kernels it picks on such a CPU; the cases are those of
# tests/golden.rs, their actors threads (qemu-user does not follow the processes llpm starts).
# Your own CPU's family needs no emulation: LLPM_RECORD_GOLDEN=1 cargo test --release --test golden.
#
#   tools/record_golden_family.sh FAMILY [--check] [TARGET_DIR]   # default /var/tmp/llpm-FAMILY
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
family=${1:?"usage: $0 x86_64-avx2|x86_64-portable [--check] [TARGET_DIR]"}
shift
mode=record
if [ "${1:-}" = "--check" ]; then mode=check; shift; fi
case "$family" in
    x86_64-avx2) cpu=x86-64-v3; qemu_cpu=Haswell ;;
    x86_64-portable) cpu=x86-64; qemu_cpu=Nehalem ;;
    *) echo "$0: no recipe for the family $family" >&2; exit 2 ;;
esac
target=${1:-/var/tmp/llpm-$family}
command -v qemu-x86_64 > /dev/null || {
    echo "$0: needs qemu-x86_64 (Debian, Ubuntu: apt-get install qemu-user)" >&2
    exit 1
}
cd "$repo"
RUSTFLAGS="-C target-cpu=$cpu" CARGO_TARGET_DIR="$target" cargo build --release -p llpm
export LLPM_GOLDEN_LLPM="qemu-x86_64 -cpu $qemu_cpu $target/release/llpm" LLPM_GOLDEN_FAMILY="$family"
if [ "$mode" = check ]; then
    exec cargo test --release --test golden
fi
# A recording fails by design (a recording never passes as a comparison): check its files.
LLPM_RECORD_GOLDEN=1 cargo test --release --test golden 2>&1 | grep -E "recorded|panicked|error" || true
for case in tests/golden/"$family"/*/; do
    test -s "$case/metrics.csv" -a -s "$case/policy.safetensors" || { echo "missing in $case" >&2; exit 1; }
done
echo "recorded $(ls tests/golden/"$family" | wc -l) cases into tests/golden/$family with: $LLPM_GOLDEN_LLPM"
