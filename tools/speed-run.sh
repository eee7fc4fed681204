#!/usr/bin/env bash
# A logged lockstep WALK run at the top speed, for docs/LOCOMOTION.md, then its analysis.
#
# The `sim-logged` profile in lockstep (CV7 IMU noise, the estimate in the loop), at these sim
# times:
#   ~3 s    STAND -> BALANCE -> WALK (a walk request), stepping in place
#   10 s    vx VX (default 1.0 m/s, slewed at the [walk.commands] limits: 3.3 s to 1.0), held
#   40 s    vx 0          50 s  BALANCE          56 s  stop; the log is written to LOG (default
#           logs/speed.mcap) and analysed into LOG's folder; `--from 15 --to 40` is the held speed.
# Usage: tools/speed-run.sh [LOG] [VX]   (needs `cargo build --release --bins`)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
log="${1:-logs/speed.mcap}"
vx="${2:-1.0}"
mkdir -p logs "$(dirname "$log")"
name=speedrun
source tools/scripts/lockstep-run.sh

lockstep_up sim-logged

at 1
echo "speed-run: process set up (log: $log, vx $vx m/s)"
# WALK is reached through STAND and BALANCE, later than `artemis command` waits for it to be
# in force (it then exits non-zero with the mode pending); the stream carries the request on.
"${sup[@]}" command --mode walk --vx 0 --vy 0 --yaw-rate 0 >/dev/null || true
at 10000
"${sup[@]}" command --vx "$vx" >/dev/null
at 40000
"${sup[@]}" command --vx 0 >/dev/null
at 50000
"${sup[@]}" command --mode balance >/dev/null || true
at 56000
lockstep_finish
