#!/usr/bin/env bash
# The main job: set up, build, and bring up the full process set on MuJoCo (sim, safety,
# controller) with the supervisor. The robot stands; the supervisor prints live status.
# Extra arguments go to `artemis up` (e.g. --lockstep). Ctrl-C stops everything.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
tools/setup.sh
# The same build as tools/artemis, so switching between the two rebuilds nothing.
tools/build.sh
exec target/release/artemis up "$@"
