#!/usr/bin/env bash
# A logged lockstep blind walk across the box field for docs/LOCOMOTION.md, then its analysis.
#
# The `sim-logged` profile in lockstep on the scene SCENE (default `boxes-low`: 40 boxes
# 1-2 cm high over x in [0.5, 4] m), with CV7 IMU noise and the estimate in the loop. The
# controller gets no terrain data. At these sim times:
#   ~3 s    STAND -> BALANCE -> WALK (a walk request), stepping in place
#   6 s     vx 0.2 m/s (slewed at the [walk.commands] limits), through the field
#   34 s    vx 0, stepping in place beyond it
#   38 s    BALANCE: the robot stops into double support
#   42 s    stop; the log is written to LOG (default logs/boxes.mcap) and analysed into LOG's
#           folder (`artemis-analyze LOG --out DIR`; `--from S --to S` analyses one phase).
# Usage: tools/box-run.sh [LOG] [SCENE]   (needs `cargo build --release --bins`)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
log="${1:-logs/boxes.mcap}"
scene="${2:-boxes-low}"
mkdir -p logs "$(dirname "$log")"
name=boxrun
source tools/scripts/lockstep-run.sh

lockstep_up sim-logged --scene "$scene"

at 1
echo "box-run: process set up on scene $scene (log: $log)"
# As in tools/walk-run.sh: WALK comes through STAND and BALANCE; the stream carries it on.
"${sup[@]}" command --mode walk --vx 0 --vy 0 --yaw-rate 0 >/dev/null || true
for step in "6000 0.2" "34000 0"; do
    read -r t vx <<<"$step"
    at "$t"
    "${sup[@]}" command --vx "$vx" >/dev/null
done
at 38000
"${sup[@]}" command --mode balance >/dev/null || true
at 42000
lockstep_finish
