//! The process set stands the robot in lockstep MuJoCo and hands over to BALANCE.

use std::time::Duration;

use artemis_integration::{Record, Stack};
use artemis_msgs::{FsmState, SafetyState};

#[test]
fn robot_stands_for_ten_seconds_without_a_safety_trip() {
    let ticks = 10_000;
    let mut s = Stack::start_lockstep("stand", ticks, &[]);
    let mut rec = Record::default();
    let last = s.run_until(Duration::from_secs(300), &mut rec, |t| {
        t.header.seq >= ticks
    });
    assert!(
        last.is_some(),
        "sim did not reach tick {ticks}: {}",
        s.log("sim")
    );
    // Safety stayed OK for every tick of the run (it trips on its own once the sim stops).
    let trips: Vec<_> = rec
        .safety
        .iter()
        .filter(|st| st.tick <= ticks && st.state() != Ok(SafetyState::Ok))
        .collect();
    assert!(
        trips.is_empty(),
        "safety tripped: {} ({})",
        trips[0].reason(),
        s.log("safety")
    );
    assert!(
        rec.safety.len() > 1000,
        "too few safety statuses: {}",
        rec.safety.len()
    );
    // STAND first, then (config/controller.toml `[balance] auto`) BALANCE, the default.
    let first = rec
        .controller
        .iter()
        .find(|c| c.state() != Ok(FsmState::Passive))
        .expect("controller status");
    assert_eq!(
        first.state(),
        Ok(FsmState::Stand),
        "{}",
        s.log("controller")
    );
    let ctl = rec.controller.last().expect("controller status");
    assert_eq!(
        ctl.state(),
        Ok(FsmState::Balance),
        "{}",
        s.log("controller")
    );
    // The sim applied the controller's commands, never damping.
    assert!(
        rec.truth.iter().all(|t| t.fallback_damping_ticks == 0),
        "{}",
        s.log("sim")
    );
    // Base height steady after the first second: within 2 cm of its mean, and standing tall.
    let settled: Vec<f64> = rec
        .truth
        .iter()
        .filter(|t| t.header.seq > 1000)
        .map(|t| t.base_position[2])
        .collect();
    assert!(
        settled.len() > 1000,
        "only {} ground-truth samples",
        settled.len()
    );
    let mean = settled.iter().sum::<f64>() / settled.len() as f64;
    let spread = settled.iter().fold(0.0f64, |m, z| m.max((z - mean).abs()));
    assert!(
        mean > 0.8,
        "base height {mean:.3} m: the robot is not standing"
    );
    assert!(
        spread < 0.02,
        "base height wanders by {spread:.3} m around {mean:.3}"
    );
}
