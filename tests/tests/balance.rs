//! The operator's BALANCE request reaches the whole-body controller in lockstep MuJoCo
//! (issue 10): STAND hands over to BALANCE, the 500 Hz planner thread solves the WBC QP on the
//! state estimate, and its torques hold the robot up through the hand-over.
//!
//! Not asserted yet, because it does not hold yet: BALANCE keeping the CoM within 1 cm of its
//! target for 30 s (the robot tips sideways within about 2 s; see issue 10's note).

use std::time::{Duration, Instant};

use artemis_integration::{Record, Stack};
use artemis_msgs::{FsmState, ModeRequest, OperatorCommand, SafetyState, SetpointField};

#[test]
fn balance_request_hands_over_from_stand_to_the_whole_body_controller() {
    let ticks: u64 = 3000;
    let mut s = Stack::start_lockstep("balance", ticks, &[]);
    let mut op_pub = s
        .bus
        .publisher::<OperatorCommand>()
        .expect("operator publisher");
    let mut rec = Record::default();
    let mut seq = 0;
    let mut next_op = Instant::now();
    let last = s.run_until(Duration::from_secs(600), &mut rec, |t| {
        // The supervisor's 10 Hz stream, as `artemis command --mode balance --pitch 0.5`
        // sends it (pitch is beyond the configured limit, so it is clamped).
        if Instant::now() >= next_op {
            next_op = Instant::now() + Duration::from_millis(100);
            seq += 1;
            let mut op = OperatorCommand::default();
            op.header.seq = seq;
            op.header.stamp_ns = artemis_bus::monotonic_ns();
            op.set_mode_request(ModeRequest::Balance);
            op.set(SetpointField::Pitch, 0.5);
            let _ = op_pub.publish(&op);
        }
        t.header.seq >= ticks
    });
    assert!(last.is_some(), "sim did not finish: {}", s.log("sim"));
    let log = s.log("controller");
    let entered = rec
        .controller
        .iter()
        .find(|c| c.state() == Ok(FsmState::Balance))
        .unwrap_or_else(|| panic!("never reached BALANCE: {log}"))
        .tick;
    // STAND first: the ramp (at least 1 s) and the settle time (0.5 s) come before BALANCE.
    assert!(entered >= 1500, "BALANCE at tick {entered}: {log}");
    let window = |c: &&artemis_msgs::ControllerStatus| c.tick >= entered && c.tick < entered + 400;
    let during: Vec<_> = rec.controller.iter().filter(window).collect();
    assert!(
        during.len() > 300,
        "{} statuses in the hand-over",
        during.len()
    );
    let end = during.last().unwrap();
    assert_eq!(end.state(), Ok(FsmState::Balance), "{log}");
    // One QP per 500 Hz step, none fell back, every one converged.
    let first = during.first().unwrap();
    let solves = end.wbc_solves - first.wbc_solves;
    assert!(
        (195..=201).contains(&solves),
        "{solves} solves in 400 ticks"
    );
    assert_eq!(end.wbc_fallbacks, 0, "{log}");
    assert!(
        during
            .iter()
            .skip(2)
            .all(|c| c.wbc_iterations > 0 && c.wbc_iterations < 50)
    );
    // The set-point in force is the clamped one, and the clamp is reported.
    assert_eq!(end.setpoint_rpy[1], 0.3);
    assert_ne!(end.clamped & SetpointField::Pitch.bit(), 0);
    // The CoM target sits over the support, at the height the robot had.
    let target = end.com_target;
    assert!(target[2] > 0.7 && target[2] < 0.9, "CoM target {target:?}");
    // The robot is still up and safety stayed OK through the hand-over.
    for t in rec
        .truth
        .iter()
        .filter(|t| t.header.seq >= entered && t.header.seq < entered + 400)
    {
        assert!(t.base_position[2] > 0.8, "base at {:?}", t.base_position);
    }
    assert!(
        rec.safety
            .iter()
            .filter(|st| st.tick < entered + 400)
            .all(|st| st.state() == Ok(SafetyState::Ok)),
        "{}",
        s.log("safety")
    );
}
