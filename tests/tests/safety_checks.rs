//! The full safety suite (docs/SAFETY.md) in the running lockstep process set: each injected fault
//! ends in HALT_DAMPING with the right rule and subject, and a nominal standing minute trips
//! nothing. Faults: a commanded self-collision, a velocity spike and an oscillating command
//! (controller `--fault-*` flags), and an actuator error byte (sim `--fault-error-byte`).

use std::time::Duration;

use artemis_integration::{Record, Stack};
use artemis_msgs::{AppliedMode, NO_JOINT, SafetyState, SafetyStatus};

const TIMEOUT: Duration = Duration::from_secs(600);
/// Tick at which faults start: the controller has ramped to the standing posture by then.
const FAULT_AT: u64 = 2500;

fn run(tag: &str, controller: &[&str], sim: &[&str], end: u64) -> (Stack, Record) {
    let mut s = Stack::start_lockstep_with(tag, end, controller, sim);
    let mut rec = Record::default();
    assert!(
        s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= end)
            .is_some(),
        "no tick {end}: {}\n{}",
        s.log("sim"),
        s.log("safety")
    );
    (s, rec)
}

fn first_trip(rec: &Record) -> Option<&SafetyStatus> {
    rec.first_trip()
}

/// Runs a fault and checks the halt: right rule code, the reason names `subject`, not before
/// the fault, and the sim damps afterwards.
fn assert_fault_halts(
    tag: &str,
    controller: &[&str],
    sim: &[&str],
    end: u64,
    rule: u16,
    joint: Option<&str>,
    reason_has: &str,
) {
    let (s, rec) = run(tag, controller, sim, end);
    let trip = first_trip(&rec)
        .unwrap_or_else(|| panic!("{tag}: safety never tripped: {}", s.log("safety")));
    assert_eq!(
        trip.check,
        rule,
        "{tag}: wrong rule, reason {:?}\n{}",
        trip.reason(),
        s.log("safety")
    );
    assert!(
        trip.trip_tick >= FAULT_AT,
        "{tag}: tripped before the fault: {}",
        trip.reason()
    );
    let expected_joint = joint
        .map(|n| {
            artemis_msgs::JOINT_NAMES
                .iter()
                .position(|j| *j == n)
                .unwrap() as u16
        })
        .unwrap_or(NO_JOINT);
    assert_eq!(trip.joint, expected_joint, "{tag}: {}", trip.reason());
    assert!(
        trip.reason().contains(reason_has),
        "{tag}: reason {:?} lacks {reason_has:?}",
        trip.reason()
    );
    assert!(
        rec.applied_after(trip.trip_tick, AppliedMode::SafetyDamping),
        "{tag}: sim did not damp after the trip"
    );
    eprintln!(
        "{tag}: tripped at tick {} ({} ticks after the fault): {}",
        trip.trip_tick,
        trip.trip_tick - FAULT_AT,
        trip.reason()
    );
}

#[test]
fn commanded_self_collision_halts_naming_the_link_pair() {
    // Forearm folded into the front of the torso, ramped at 1 rad/s (slow enough for the
    // velocity check).
    assert_fault_halts(
        "collide",
        &["--fault-posture", "left_elbow_pitch:2500:-1.5"],
        &[],
        5000,
        100,
        None,
        "left_fore_arm",
    );
}

#[test]
fn velocity_spike_halts_naming_the_joint() {
    assert_fault_halts(
        "velspike",
        &["--fault-velocity-step", "neck_pan:2500:1.0"],
        &[],
        3500,
        101,
        Some("neck_pan"),
        "joint_velocity neck_pan",
    );
}

#[test]
fn oscillating_command_halts_naming_the_joint() {
    assert_fault_halts(
        "oscillate",
        &["--fault-oscillation", "left_elbow_pitch:2500:0.05:15"],
        &[],
        4000,
        106,
        Some("left_elbow_pitch"),
        "joint_oscillation left_elbow_pitch",
    );
}

#[test]
fn actuator_fault_byte_halts_naming_the_joint() {
    // 0x10: joint limit exceeded (a fault bit, docs/PROTOCOLS.md 1.7).
    assert_fault_halts(
        "errbyte",
        &[],
        &["--fault-error-byte", "left_knee_pitch:2500:0x10"],
        3000,
        107,
        Some("left_knee_pitch"),
        "actuator_error left_knee_pitch",
    );
}

#[test]
fn actuator_warning_byte_does_not_halt() {
    // 0x03: communication + overheat warnings clear themselves and must not halt the robot
    // (docs/PROTOCOLS.md 1.7).
    let (s, rec) = run(
        "warnbyte",
        &[],
        &["--fault-error-byte", "left_knee_pitch:2500:0x03"],
        3500,
    );
    assert!(
        first_trip(&rec).is_none(),
        "warning byte tripped: {}",
        s.log("safety")
    );
    // Not tripping proves nothing unless safety saw the byte: it logs each joint's warnings.
    let log = s.log("safety");
    let line = log
        .lines()
        .find(|l| l.contains("actuator warning left_knee_pitch 0x03"))
        .unwrap_or_else(|| panic!("safety did not report the warning:\n{log}"));
    let tick: u64 = line
        .split("tick ")
        .nth(1)
        .and_then(|t| t.split(':').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no tick in {line:?}"));
    assert!(
        (FAULT_AT..FAULT_AT + 10).contains(&tick),
        "warning reported at tick {tick}, injected from {FAULT_AT}"
    );
    assert_eq!(
        log.matches("actuator warning").count(),
        1,
        "only the injected warning, once: {log}"
    );
    // Safety kept judging ticks after the warning (its status went on, still OK).
    assert!(
        rec.safety
            .iter()
            .any(|st| st.tick > tick + 500 && st.state() == Ok(SafetyState::Ok)),
        "no OK safety status after the warning"
    );
}

#[test]
fn a_nominal_standing_minute_trips_nothing() {
    let (s, rec) = run("nominal60", &[], &[], 60_000);
    assert!(
        rec.safety.len() > 50_000,
        "only {} safety statuses",
        rec.safety.len()
    );
    if let Some(t) = first_trip(&rec) {
        panic!(
            "nominal standing tripped at tick {}: {}\n{}",
            t.trip_tick,
            t.reason(),
            s.log("safety")
        );
    }
    // The controller was standing (commanding) for most of it.
    assert!(
        rec.truth
            .iter()
            .filter(|t| t.applied_mode() == Ok(AppliedMode::Command))
            .count()
            > 50_000
    );
}

#[test]
fn a_shove_on_the_torso_halts_on_the_imu() {
    // IMU spike: a 2000 N, 50 ms shove forward on the torso (sim SimPush), ~50 m/s² on a
    // ~39 kg robot, sustained over several 500 Hz IMU samples.
    let end = 3500;
    let mut s = Stack::new("imushove");
    s.spawn(
        "safety",
        "artemis-safety",
        &["--config", "config/safety.toml", "--lockstep"],
    );
    s.spawn("controller", "artemis-controller", &["--lockstep"]);
    let mut push = s.bus.publisher::<artemis_msgs::SimPush>().unwrap();
    let end_s = end.to_string();
    s.spawn("sim", "artemis-sim", &["--lockstep", "--max-ticks", &end_s]);
    let mut rec = Record::default();
    assert!(
        s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= FAULT_AT)
            .is_some()
    );
    push.publish(&artemis_msgs::SimPush::new(
        "body",
        [2000.0, 0.0, 0.0],
        0.05,
    ))
    .unwrap();
    assert!(
        s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= end)
            .is_some()
    );
    let trip = first_trip(&rec)
        .unwrap_or_else(|| panic!("shove: safety never tripped: {}", s.log("safety")));
    assert!(
        trip.check == 104 || trip.check == 105,
        "shove: expected an IMU rule, got {:?}\n{}",
        trip.reason(),
        s.log("safety")
    );
    assert!(trip.trip_tick >= FAULT_AT && trip.reason().starts_with("imu_"));
    assert_eq!(trip.joint, NO_JOINT);
    eprintln!(
        "shove: tripped at tick {}: {}",
        trip.trip_tick,
        trip.reason()
    );
}
