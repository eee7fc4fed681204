#!/usr/bin/env bash
# The long fuzz run of docs/RELIABILITY.md ("Fuzzing"): every target in turn, in release, at
# the lowest CPU priority (it is CPU-heavy), N inputs each or at most SECONDS per target.
# Usage: tools/fuzz-long.sh [N] [SECONDS] [SEED]   (defaults: 10000000, no time cap, 1)
# Exits 1 if any target fails; the failing input is in target/fuzz-failures/.
set -uo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
n="${1:-10000000}"
secs="${2:-}"
seed="${3:-1}"
cargo build --release -p artemis-fuzz >&2 || exit 1
bin="${CARGO_TARGET_DIR:-target}/release/artemis-fuzz"
cap=()
[ -n "$secs" ] && cap=(--max-time "$secs")
status=0
for t in $("$bin" --list | cut -d' ' -f1); do
    out="$(nice -n 19 "$bin" "$t" --iterations "$n" --seed "$seed" "${cap[@]}" 2>&1)"
    rc=$?
    printf '%s\n' "$out" | grep -v ' inputs, '
    [ "$rc" -eq 0 ] || status=1
done
exit "$status"
