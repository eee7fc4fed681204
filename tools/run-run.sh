#!/usr/bin/env bash
# A logged lockstep RUN session for docs/LOCOMOTION.md (Section 4.3.2), then its analysis.
#
# The `sim-logged` profile in lockstep (sim with CV7 IMU noise, safety, controller with the
# estimate in the loop, MCAP logger), driven with `artemis command` at these sim times:
#   ~3 s    STAND -> BALANCE -> WALK -> RUN (a run request; lift-off 0.7, swing 0.4 s):
#           running in place
#   34 s    vx 0.5 m/s;  40 s WALK, 46 s RUN, 52 s WALK, 58 s RUN (the walk-run continuum:
#           the lift-off percentage slews between 1 and 0.7 without a stop)
#   64 s    vx 1.0    76 s  1.2 m/s (each held about 10 s after its slew)
#   88 s    stop (a ramp to 1.4 m/s tripped the left ankle pitch limit 0.4 s in); the log is written to LOG (default logs/run.mcap) and analysed into LOG's
#           folder (`artemis-analyze LOG --out DIR`; `--from S --to S` analyses one phase).
# Usage: tools/run-run.sh [LOG]   (needs `cargo build --release --bins`)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
log="${1:-logs/run.mcap}"
mkdir -p logs "$(dirname "$log")"
name=runrun
source tools/scripts/lockstep-run.sh

lockstep_up sim-logged

at 1
echo "run-run: process set up (log: $log)"
# RUN is reached through STAND, BALANCE and WALK, later than `artemis command` waits for it
# (it then exits non-zero with the mode pending); the stream carries the request on.
"${sup[@]}" command --mode run --lift-off 0.7 --vx 0 --vy 0 --yaw-rate 0 >/dev/null || true
at 34000
"${sup[@]}" command --vx 0.5 >/dev/null
for step in "40000 walk" "46000 run" "52000 walk" "58000 run"; do
    read -r t mode <<<"$step"
    at "$t"
    "${sup[@]}" command --mode "$mode" >/dev/null || true
done
for step in "64000 1.0" "76000 1.2"; do
    read -r t vx <<<"$step"
    at "$t"
    "${sup[@]}" command --vx "$vx" >/dev/null
done
at 88000
lockstep_finish
