#!/usr/bin/env bash
# A logged lockstep WALK run for docs/LOCOMOTION.md, then its analysis.
#
# The `sim-logged` profile in lockstep (sim with CV7 IMU noise, safety, controller with the
# estimate in the loop, MCAP logger), driven the way an operator would with `artemis command`
# and pushes at the pelvis (`artemis-bus-probe push`), at these sim times:
#   ~3 s    STAND -> BALANCE -> WALK (a walk request), stepping in place
#   20 s    vx 0.2 m/s    30 s  0.4 m/s    40 s  0.6 m/s    50 s  0.8 m/s (held 10 s each)
#   60 s    vx 0          70, 74 s   pushes while stepping in place (forward, left)
#   80 s    BALANCE: the robot stops into double support
#   90 s    stop; the log is written to LOG (default logs/walk.mcap) and analysed into LOG's
#           folder (`artemis-analyze LOG --out DIR`; `--from S --to S` analyses one phase).
# The velocity command slews at the [walk.commands] limits, so each step is a short ramp.
# Usage: tools/walk-run.sh [LOG] [PUSH_N]   (needs `cargo build --release --bins`)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
log="${1:-logs/walk.mcap}"
push_n="${2:-40}"
mkdir -p logs "$(dirname "$log")"
name=walkrun
source tools/scripts/lockstep-run.sh

lockstep_up sim-logged

at 1
echo "walk-run: process set up (log: $log)"
# WALK is reached through STAND and BALANCE, later than `artemis command` waits for it to be
# in force (it then exits non-zero with the mode pending); the stream carries the request on.
"${sup[@]}" command --mode walk --vx 0 --vy 0 --yaw-rate 0 >/dev/null || true
for step in "20000 0.2" "30000 0.4" "40000 0.6" "50000 0.8" "60000 0"; do
    read -r t vx <<<"$step"
    at "$t"
    "${sup[@]}" command --vx "$vx" >/dev/null
done
for push in "70000 $push_n 0" "74000 0 $push_n"; do
    read -r t fx fy <<<"$push"
    at "$t"
    "${probe[@]}" push body "$fx" "$fy" 0 0.1 >/dev/null
done
at 80000
"${sup[@]}" command --mode balance >/dev/null || true
at 90000
lockstep_finish
