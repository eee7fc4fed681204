# Sourced by tools/balance-run.sh, tools/walk-run.sh and the other *-run.sh scripts: a logged lockstep run of a launch
# profile through the supervisor, timed in sim ticks, then its analysis.
# The caller has cd'ed to the repository root and set `log` (the MCAP to keep) and `name`.
run="$(mktemp -d)"
export ARTEMIS_IOX_PREFIX="${name}$$_"
sup=(target/release/artemis --run-dir "$run")
probe=(target/release/artemis-bus-probe)

# Starts profile $1 in lockstep (further arguments go to `artemis up`, e.g. `--scene NAME`);
# the process set goes down on any exit.
lockstep_up() {
    local profile="$1"
    shift
    "${sup[@]}" up --lockstep --profile "$profile" --quiet "$@" >"$run/up.log" 2>&1 &
    up_pid=$!
    trap '"${sup[@]}" down >/dev/null 2>&1 || true; wait "$up_pid" 2>/dev/null || true' EXIT
}

# The sim tick the supervisor last saw (0 before the first joint state).
tick() {
    "${sup[@]}" status --json 2>/dev/null |
        python3 -c 'import json,sys
try: print((json.load(sys.stdin).get("robot") or {}).get("joint_state_tick") or 0)
except Exception: print(0)'
}

# Waits for sim tick $1 (1 tick = 1 ms of sim time).
at() {
    while (($(tick) < $1)); do sleep 0.02; done
}

# Stops the set, moves the log to $log and analyses it into $log's folder.
lockstep_finish() {
    "${sup[@]}" status
    "${sup[@]}" down >/dev/null
    wait "$up_pid" || true
    trap - EXIT
    if [[ "$log" != logs/sim.mcap ]]; then
        mv logs/sim.mcap "$log"
    fi
    local out
    out="$(dirname "$log")/$(basename "$log" .mcap)-analysis"
    target/release/artemis-analyze "$log" --out "$out"
}
