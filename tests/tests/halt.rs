//! A crashed, hung or misbehaving controller, or a dead safety process, ends in damping
//! (issue 3). Halt latency is asserted in sim ticks, which lockstep makes deterministic.

use std::time::Duration;

use artemis_integration::{Record, Stack};
use artemis_msgs::{AppliedMode, SafetyState, SafetyStatus};
use nix::sys::signal::Signal;

const TIMEOUT: Duration = Duration::from_secs(120);

/// Runs to tick `fault_at`, calls `fault`, runs to tick `end`; returns what was seen. The sim
/// stops at `end`.
fn run_with_fault(
    tag: &str,
    controller_args: &[&str],
    fault_at: u64,
    end: u64,
    fault: impl FnOnce(&mut Stack),
) -> (Stack, Record) {
    run_with_fault_sim_to(tag, controller_args, fault_at, end, end, fault)
}

/// [`run_with_fault`] with the sim running on to `sim_ticks` (≥ `end`), for tests that go on.
fn run_with_fault_sim_to(
    tag: &str,
    controller_args: &[&str],
    fault_at: u64,
    end: u64,
    sim_ticks: u64,
    fault: impl FnOnce(&mut Stack),
) -> (Stack, Record) {
    let mut s = Stack::start_lockstep_with(tag, sim_ticks, controller_args, &[]);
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
    rec.first_trip()
}

fn applied_after(rec: &Record, from: u64, mode: AppliedMode) -> bool {
    rec.applied_after(from, mode)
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
    let (mut s, mut rec) = run_with_fault_sim_to("stop", &[], 2000, 3000, 6000, |s| {
        s.signal("controller", Signal::SIGSTOP)
    });
    assert_halts_within_3_ticks(&s, &rec, "SIGSTOP");
    let trip = *first_trip(&rec).unwrap();

    // A hung controller that resumes is still alive (a stray signal must not kill it) and
    // cannot clear the latch by itself: only an operator re-arm does (Section 3.1.4).
    s.signal("controller", Signal::SIGCONT);
    let resumed_from = rec.controller.len();
    assert!(
        // 10 ticks past 4000: safety status 4000 may come after the sim's sample of tick 4000.
        s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= 4010)
            .is_some(),
        "no tick 4010: {}",
        s.log("sim")
    );
    assert_eq!(
        s.wait_exit("controller", Duration::from_millis(10)),
        None,
        "{}",
        s.log("controller")
    );
    // Without this the latch check below would hold for a controller that never ran again.
    let resumed: Vec<_> = rec.controller[resumed_from..]
        .iter()
        .filter(|c| c.tick > 3000)
        .collect();
    assert!(
        !resumed.is_empty(),
        "the resumed controller published nothing: {}",
        s.log("controller")
    );
    let after_trip: Vec<_> = rec
        .safety
        .iter()
        .filter(|st| st.tick > trip.trip_tick)
        .collect();
    assert!(
        after_trip.iter().any(|st| st.tick >= 4000),
        "no safety status up to tick 4000"
    );
    if let Some(st) = after_trip
        .iter()
        .find(|st| st.state() != Ok(SafetyState::HaltDamping) || st.trip_tick != trip.trip_tick)
    {
        panic!(
            "the latch did not hold after the controller resumed: tick {} state {:?} trip tick {}\n{}",
            st.tick,
            st.state(),
            st.trip_tick,
            s.log("safety")
        );
    }
    assert!(
        applied_after(&rec, trip.trip_tick, AppliedMode::SafetyDamping),
        "the sim stopped damping before a re-arm: {}",
        s.log("sim")
    );

    // The explicit re-arm (one operator sample with rearm = 1) clears it, and the sim stops
    // applying safety damping.
    let mut op = s
        .bus
        .publisher::<artemis_msgs::OperatorCommand>()
        .expect("operator publisher");
    let mut cmd = artemis_msgs::OperatorCommand {
        rearm: 1,
        ..Default::default()
    };
    cmd.header.seq = 1;
    cmd.header.stamp_ns = artemis_bus::monotonic_ns();
    op.publish(&cmd).expect("re-arm");
    let rearmed_from = rec.safety.len();
    let ok = s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= 6000);
    assert!(ok.is_some(), "no tick 6000: {}", s.log("sim"));
    let rearm = rec.safety[rearmed_from..]
        .iter()
        .find(|st| st.state() == Ok(SafetyState::Ok))
        .unwrap_or_else(|| panic!("the re-arm did not clear the latch: {}", s.log("safety")));
    assert!(
        rec.truth
            .iter()
            .any(|t| t.header.seq > rearm.tick + 1
                && t.applied_mode() != Ok(AppliedMode::SafetyDamping)),
        "the sim kept safety damping after the re-arm: {}",
        s.log("sim")
    );
    eprintln!(
        "SIGSTOP: tripped at {}, latched through tick 4000, re-armed at {}",
        trip.trip_tick, rearm.tick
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
