//! A crashed, hung or misbehaving controller, or a dead safety process, ends in damping
//! (issue 3). Halt latency is asserted in sim ticks, which lockstep makes deterministic.

use std::time::Duration;

use artemis_integration::{Record, Stack};
use artemis_msgs::{AppliedMode, SafetyState, SafetyStatus};
use nix::sys::signal::Signal;

const TIMEOUT: Duration = Duration::from_secs(120);

/// Runs to tick `fault_at`, calls `fault`, runs to tick `end`; returns what was seen.
fn run_with_fault(
    tag: &str,
    controller_args: &[&str],
    fault_at: u64,
    end: u64,
    fault: impl FnOnce(&mut Stack),
) -> (Stack, Record) {
    let mut s = Stack::new(tag);
    s.spawn(
        "safety",
        "artemis-safety",
        &["--config", "config/safety.toml", "--lockstep"],
    );
    // In lockstep the controller waits for the plan of its own tick (deterministic).
    let mut ctl = vec!["--lockstep"];
    ctl.extend_from_slice(controller_args);
    s.spawn("controller", "artemis-controller", &ctl);
    let end_s = end.to_string();
    s.spawn("sim", "artemis-sim", &["--lockstep", "--max-ticks", &end_s]);
    let mut rec = Record::default();
    assert!(
        s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= fault_at)
            .is_some(),
        "no tick {fault_at}: {}",
        s.log("sim")
    );
    fault(&mut s);
    assert!(
        s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= end)
            .is_some(),
        "no tick {end}: {}",
        s.log("sim")
    );
    (s, rec)
}

fn first_trip(rec: &Record) -> Option<&SafetyStatus> {
    rec.safety
        .iter()
        .find(|st| st.state() == Ok(SafetyState::HaltDamping))
}

/// The sim applied `mode` on every tick after `from` (ground truth of tick k reports k − 1).
fn applied_after(rec: &Record, from: u64, mode: AppliedMode) -> bool {
    let after: Vec<_> = rec
        .truth
        .iter()
        .filter(|t| t.header.seq > from + 1)
        .collect();
    !after.is_empty() && after.iter().all(|t| t.applied_mode() == Ok(mode))
}

fn assert_halts_within_3_ticks(s: &Stack, rec: &Record, what: &str) {
    let trip = first_trip(rec)
        .unwrap_or_else(|| panic!("{what}: safety never tripped: {}", s.log("safety")));
    let latency = trip.trip_tick - trip.last_valid_command_seq;
    assert!(
        trip.last_valid_command_seq > 0,
        "{what}: no valid command before the trip"
    );
    assert!(
        latency <= 3,
        "{what}: halt latency {latency} ticks ({})",
        trip.reason()
    );
    assert!(
        applied_after(rec, trip.trip_tick, AppliedMode::SafetyDamping),
        "{what}: sim did not damp: {}",
        s.log("sim")
    );
}

#[test]
fn sigkill_of_the_controller_halts_within_3_ticks_and_the_sim_damps() {
    let (s, rec) = run_with_fault("kill", &[], 2000, 3000, |s| {
        s.signal("controller", Signal::SIGKILL)
    });
    assert_halts_within_3_ticks(&s, &rec, "SIGKILL");
    let trip = first_trip(&rec).unwrap();
    assert!(
        trip.trip_tick >= 2000,
        "tripped before the fault: {}",
        trip.reason()
    );
}

#[test]
fn sigstop_of_the_controller_halts_within_3_ticks_and_the_sim_damps() {
    let (mut s, rec) = run_with_fault("stop", &[], 2000, 3000, |s| {
        s.signal("controller", Signal::SIGSTOP)
    });
    assert_halts_within_3_ticks(&s, &rec, "SIGSTOP");
    // A hung controller that resumes is still alive (a stray signal must not kill it) and
    // cannot clear the latch by itself.
    s.signal("controller", Signal::SIGCONT);
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert_eq!(
        s.wait_exit("controller", std::time::Duration::from_millis(10)),
        None,
        "{}",
        s.log("controller")
    );
}

#[test]
fn nan_command_halts_within_3_ticks_and_the_sim_damps() {
    let (s, rec) = run_with_fault(
        "nan",
        &["--fault-nan-after-tick", "2000"],
        1500,
        3000,
        |_| {},
    );
    assert_halts_within_3_ticks(&s, &rec, "NaN");
    let trip = first_trip(&rec).unwrap();
    assert!(
        trip.trip_tick >= 2000 && trip.trip_tick <= 2003,
        "trip at {}: {}",
        trip.trip_tick,
        trip.reason()
    );
    assert!(
        trip.reason().to_lowercase().contains("finite") || trip.reason().contains("NaN"),
        "{}",
        trip.reason()
    );
    // The sim never applied the NaN command.
    assert!(
        rec.truth
            .iter()
            .all(|t| t.tau_applied.iter().all(|x| x.is_finite()))
    );
}

#[test]
fn killing_safety_makes_the_sim_damp_on_its_own() {
    let (s, rec) = run_with_fault("safety", &[], 2000, 3000, |s| {
        s.signal("safety", Signal::SIGKILL)
    });
    let damped: Vec<_> = rec
        .truth
        .iter()
        .filter(|t| t.applied_mode() == Ok(AppliedMode::FallbackDamping))
        .collect();
    let first = damped
        .first()
        .unwrap_or_else(|| panic!("the sim never damped: {}", s.log("sim")));
    // defence.safety_stale_ticks = 20 in config/sim.toml.
    assert!(
        first.header.seq > 2000 && first.header.seq <= 2000 + 25,
        "fallback damping began at tick {}",
        first.header.seq
    );
    assert!(
        applied_after(&rec, first.header.seq, AppliedMode::FallbackDamping),
        "{}",
        s.log("sim")
    );
}
