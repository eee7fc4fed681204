//! Replay exactness: in lockstep the 500 Hz step runs on every second tick in a
//! fixed order, so a run is deterministic and `artemis-replay` reproduces it. A short lockstep
//! run of the real process set (sim with CV7 IMU noise, safety, controller, and the MCAP logger
//! started first) goes through STAND into BALANCE, with operator set-point changes arriving
//! asynchronously as they do from the supervisor; `artemis-replay --tol 0` then feeds the
//! logged inputs to a fresh controller and must reproduce every logged command bit for bit.

use std::process::Command;
use std::time::{Duration, Instant};

use artemis_integration::{Record, Stack, assert_replays, binary, launch_profile};
use artemis_msgs::{FsmState, ModeRequest, OperatorCommand, SetpointField};

#[test]
fn artemis_replay_reproduces_a_lockstep_balance_run_bit_for_bit() {
    let ticks = 4000;
    let mut s = Stack::new("replay");
    let log = s.dir().join("run.mcap");
    s.spawn_logger(&log).unwrap_or_else(|e| panic!("{e}"));
    s.spawn_lockstep(ticks, &[]);
    let mut op = s.bus.publisher::<OperatorCommand>().expect("operator");
    let mut cmd = OperatorCommand::default();
    cmd.set_mode_request(ModeRequest::Balance);
    let mut rec = Record::default();
    let mut next = Instant::now();
    let done = s.run_until(Duration::from_secs(600), &mut rec, |t| {
        // The operator's 10 Hz stream (wall time), with a pitch command once BALANCE runs.
        if t.header.seq > 2500 {
            cmd.set(SetpointField::Pitch, 0.05);
        }
        if Instant::now() >= next {
            next = Instant::now() + Duration::from_millis(100);
            cmd.header.seq += 1;
            cmd.header.stamp_ns = artemis_bus::monotonic_ns();
            let _ = op.publish(&cmd);
        }
        t.header.seq >= ticks
    });
    assert!(done.is_some(), "sim did not finish: {}", s.log("sim"));
    assert_eq!(s.wait_exit("sim", Duration::from_secs(30)), Some(0));
    let st = rec
        .controller
        .iter()
        .rev()
        .find(|c| c.tick <= ticks)
        .expect("controller status");
    assert_eq!(st.state(), Ok(FsmState::Balance), "{}", s.log("controller"));
    assert!(st.wbc_solves > 500, "only {} QPs", st.wbc_solves);
    assert_eq!(st.setpoint_rpy[1], 0.05, "the pitch command never arrived");
    s.signal("controller", nix::sys::signal::Signal::SIGTERM);
    s.stop_logger().unwrap_or_else(|e| panic!("{e}"));
    let report = assert_replays(&log);
    // Every command of the run was compared (the controller answers every sim tick).
    let replayed: u64 = report
        .split_whitespace()
        .nth(1)
        .and_then(|n| n.parse().ok())
        .expect("replayed count");
    assert!(replayed >= ticks, "replayed only {replayed} ticks");
}

/// The shipped way of logging (`artemis up --profile sim-logged --lockstep`): the profile starts
/// the logger before the controller, so the log replays bit for bit from a fresh controller.
#[test]
fn the_sim_logged_profile_writes_a_log_that_replays_bit_for_bit() {
    let mut s = Stack::new("replayprof");
    let run_dir = s.dir().join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    let log = s.dir().join("sim.mcap");
    let out = format!("{:?}", log.display().to_string());
    let profile = launch_profile(
        "sim-logged",
        s.dir(),
        &[("\"logs/sim.mcap\"", out.as_str())],
    );
    s.spawn_supervisor(&run_dir, &profile, &["--lockstep", "--no-realtime"]);
    let mut rec = Record::default();
    let done = s.run_until(Duration::from_secs(600), &mut rec, |t| t.header.seq >= 4000);
    assert!(done.is_some(), "no tick 4000: {}", s.log("supervisor"));
    let st = rec.controller.last().expect("controller status");
    assert_eq!(st.state(), Ok(FsmState::Balance), "{}", s.log("supervisor"));
    let down = Command::new(binary("artemis"))
        .arg("--run-dir")
        .arg(&run_dir)
        .arg("down")
        .output()
        .unwrap();
    assert!(
        down.status.success(),
        "{}",
        String::from_utf8_lossy(&down.stderr)
    );
    assert_eq!(s.wait_exit("supervisor", Duration::from_secs(60)), Some(0));
    assert_replays(&log);
}
