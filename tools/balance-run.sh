#!/usr/bin/env bash
# A logged lockstep BALANCE run for docs/LOCOMOTION.md, then its analysis.
#
# The `sim-logged` profile in lockstep (sim with CV7 IMU noise, safety, controller with the
# estimate in the loop, MCAP logger), driven the way an operator would with `artemis command`
# and pushes at the pelvis (`artemis-bus-probe push`), at these sim times:
#   ~1.5 s  STAND hands over to BALANCE (auto)
#   10 s    body pitch 0.1 rad      15 s  CoM 3 cm lower      20 s  back to the start set-point
#   24, 28, 32, 36 s   65 N x 0.1 s pushes forward, backward, left, right
#   40 s    stop; the log is written to LOG (default logs/balance.mcap) and analysed into
#           LOG's folder (`artemis-analyze LOG --out DIR`; `--from S --to S` analyses one phase).
# Usage: tools/balance-run.sh [LOG]      (needs `cargo build --release --bins`)
#
# QP_EXPORT=FILE (and optionally QP_EXPORT_EVERY=K) also exports the whole-body QPs the
# controller solves (`artemis-controller --export-qp FILE --export-qp-every K`,
# docs/QP-EXPORT.md) through a copy of the profile with those flags on the controller.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
log="${1:-logs/balance.mcap}"
mkdir -p logs "$(dirname "$log")"
name=balrun
source tools/scripts/lockstep-run.sh

profile=sim-logged
if [[ -n "${QP_EXPORT:-}" ]]; then
    profile="$run/sim-logged-qp.toml"
    mkdir -p "$(dirname "$QP_EXPORT")"
    python3 - config/launch/sim-logged.toml "$profile" "$QP_EXPORT" "${QP_EXPORT_EVERY:-1}" <<'PY'
import sys
src, dst, path, every = sys.argv[1:]
old = 'lockstep_command = ["target/release/artemis-controller", "--lockstep"]'
text = open(src).read()
if old not in text:
    sys.exit("balance-run: the controller's lockstep_command in " + src + " has changed")
new = old[:-1] + f', "--export-qp", "{path}", "--export-qp-every", "{every}"]'
open(dst, "w").write(text.replace(old, new))
PY
    echo "balance-run: exporting every ${QP_EXPORT_EVERY:-1}. QP to $QP_EXPORT"
fi
lockstep_up "$profile"

at 1
echo "balance-run: process set up (log: $log)"
at 10000
"${sup[@]}" command --pitch 0.1 >/dev/null
at 15000
"${sup[@]}" command --pitch 0 >/dev/null
# The height BALANCE holds: its CoM target over the support points, which lie on the floor
# (z = 0 in the estimate's world within a millimetre).
height=$("${sup[@]}" status --json | python3 -c 'import json,sys
print(round(json.load(sys.stdin)["robot"]["setpoint"]["com_target"][2], 4))')
"${sup[@]}" command --height "$(python3 -c "print(round($height - 0.03, 4))")" >/dev/null
at 20000
"${sup[@]}" command --height "$height" >/dev/null
for push in "24000 65 0" "28000 -65 0" "32000 0 65" "36000 0 -65"; do
    read -r t fx fy <<<"$push"
    at "$t"
    "${probe[@]}" push body "$fx" "$fy" 0 0.1 >/dev/null
done
at 40000
lockstep_finish
