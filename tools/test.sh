#!/usr/bin/env bash
# The test command: set up, build every binary (the integration tests start the real
# processes), then run the whole workspace's tests. Extra arguments go to `cargo test`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
tools/setup.sh
cargo build --workspace --bins
cargo test --workspace --no-fail-fast "$@"
# A fast subset of the fault matrix (docs/RELIABILITY.md; the whole matrix and 100 cycles are
# `tools/fault-matrix [--cycles 100]`): the rows no integration test covers, 5 kill/restart cycles.
"${CARGO_TARGET_DIR:-target}/debug/artemis-fault-matrix" --cycles 5 --only controller-garbage \
    --only checksum-storm --only serial-garbage --only bad-config --only logger-sigkill
