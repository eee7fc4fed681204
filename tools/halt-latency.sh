#!/usr/bin/env sh
# Halt latency in real time (docs/BENCHMARKS.md "Halt latency in real time"): builds the
# release binaries (tools/build.sh) and runs artemis-halt-latency from the repository root, e.g.
#   tools/halt-latency.sh --kills 50 --stops 50            # the sim profile's real-time settings
#   tools/halt-latency.sh --kills 50 --stops 50 --no-realtime
set -eu
root=$(CDPATH= cd -- "$(dirname -- "$0")/.." && pwd)
cd "$root"
tools/build.sh --quiet
exec target/release/artemis-halt-latency "$@"
