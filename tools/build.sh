#!/usr/bin/env sh
# The one release build of the project's binaries. tools/run.sh and tools/artemis both call it:
# building the same set of packages gives cargo one feature set, so switching between the two
# never rebuilds the project's crates (a `-p` subset unifies features differently and did).
# Extra arguments go to cargo (e.g. --quiet).
set -eu
root=$(CDPATH= cd -- "$(dirname -- "$0")/.." && pwd)
cd "$root"
exec cargo build --release --bins "$@"
