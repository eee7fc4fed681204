//! WALK in lockstep MuJoCo with the state estimate in the loop (Sections 3.2.2–3.2.5, 4.3.1): one stack walks a
//! scripted session the way an operator drives it, a 10 Hz stream of `OperatorCommand`s:
//! stepping in place for 60 s, forward, backward, sideways, turning on the spot, back to
//! stepping in place, then a BALANCE request that stops it into double support.
//!
//! "Falling" is the pelvis dropping below 0.6 m (standing height 0.88 m), any link other than
//! the feet touching the ground (`SimGroundTruth::non_foot_contacts`), or safety tripping.
//! Velocities are measured on ground truth over the last 5 s of each segment.

use artemis_integration::crossing::{self, Course};
use artemis_integration::stepping::{ONE_STACK, Session, within};
use artemis_msgs::{FsmState, ModeRequest};

#[test]
fn walks_in_place_forward_backward_sideways_turns_and_stops_into_balance() {
    let _one = ONE_STACK.lock().unwrap_or_else(|e| e.into_inner());
    // Segment ends, s of sim time after WALK starts.
    const IN_PLACE: f64 = 60.0;
    const SEG: f64 = 12.0;
    let mut r = Session::start("walk", 200_000);
    r.velocity(0.0, 0.0, 0.0);
    // STAND → BALANCE → WALK (a walk request goes through both).
    r.run_to(6000);
    let t0 = r.first_tick_in(FsmState::Walk);
    let at = |s: f64| t0 + (s * 1000.0) as u64;

    r.run_to(at(IN_PLACE));
    r.assert_walking(t0, at(IN_PLACE), FsmState::Walk);
    let steps = r.touchdowns(t0, at(IN_PLACE));
    // Swing time 0.45 s in place, one foot at a time: ~133 touchdowns in 60 s.
    assert!(steps >= 120, "{steps} touchdowns in {IN_PLACE} s");
    let v = r.mean_velocity(at(IN_PLACE - 30.0), at(IN_PLACE));
    assert!(
        v[0].hypot(v[1]) < 0.05,
        "drift while stepping in place: {v:?}"
    );
    eprintln!("in place: {steps} touchdowns in {IN_PLACE} s, drift {v:.3?}");

    let mut end = IN_PLACE;
    for (name, cmd, axis) in [
        ("forward", [0.3, 0.0, 0.0], 0),
        ("backward", [-0.2, 0.0, 0.0], 0),
        ("sideways", [0.0, 0.15, 0.0], 1),
        ("turning", [0.0, 0.0, 0.3], 2),
    ] {
        r.velocity(cmd[0], cmd[1], cmd[2]);
        let start = end;
        end += SEG;
        r.run_to(at(end));
        r.assert_walking(t0, at(end), FsmState::Walk);
        let v = r.mean_velocity(at(end - 5.0), at(end));
        eprintln!("{name}: commanded {cmd:?}, measured {v:.3?}");
        assert!(
            within(v[axis], cmd[axis], 0.1),
            "{name}: commanded {cmd:?}, measured {v:?} over the last 5 s of {start}..{end} s"
        );
    }

    // Stop: step in place, then ask for BALANCE.
    r.velocity(0.0, 0.0, 0.0);
    end += 5.0;
    r.run_to(at(end));
    r.cmd.set_mode_request(ModeRequest::Balance);
    end += 10.0;
    r.run_to(at(end));
    let balance = r
        .statuses(at(end - 10.0), at(end))
        .find(|c| c.state() == Ok(FsmState::Balance))
        .map(|c| c.tick)
        .unwrap_or_else(|| panic!("never stopped into BALANCE: {}", r.s.log("controller")));
    r.assert_walking(balance, at(end), FsmState::Balance);
    let held = r.max_com_error_xy(at(end - 4.0), at(end));
    eprintln!(
        "stopped into BALANCE {:.2} s after the request; CoM within {:.1} mm of its target \
         over the last 4 s",
        (balance - at(end - 10.0)) as f64 * 1e-3,
        held * 1e3
    );
    assert!(held < 0.01, "CoM {held} m from its target in BALANCE");
}

/// Forward speed held for 20 s in CI (ramped at the `[walk.commands]` slew limit). With a
/// 0.45 s swing throughout, 0.6 m/s came within 0.001 rad of the hip roll limit or tripped the
/// thigh-forearm self-collision margin; with the 0.35 s swing CI held 0.8, and with the
/// Walking column's angular-momentum weight of 1 about x and y it holds 1.0 (3 of 3 runs;
/// 1.1 fell in 2 of 2 within 20 s; docs/LOCOMOTION.md).
const TOP_SPEED: f64 = 1.0;
/// Largest impulse survived while stepping in place, at random gait phase and direction:
/// `PUSH_N` for 0.1 s at the pelvis (docs/LOCOMOTION.md). 60 N passed 3 of 3 runs with these
/// phases and directions, 80 N fell; 40 N before the Walking column's angular-momentum change.
const PUSH_N: f64 = 60.0;

#[test]
fn sustains_top_speed_for_20_s_and_recovers_pushes_by_stepping() {
    let _one = ONE_STACK.lock().unwrap_or_else(|e| e.into_inner());
    let mut r = Session::start("walkfast", 200_000);
    let mut push =
        r.s.bus
            .publisher::<artemis_msgs::SimPush>()
            .expect("push publisher");
    r.velocity(0.0, 0.0, 0.0);
    r.run_to(6000);
    let t0 = r.first_tick_in(FsmState::Walk);
    let at = |s: f64| t0 + (s * 1000.0) as u64;
    r.run_to(at(3.0));
    // Ramp: the slew limiter takes TOP_SPEED / 0.3 m/s² = 2 s; settle, then hold 20 s.
    r.velocity(TOP_SPEED, 0.0, 0.0);
    r.run_to(at(8.0));
    r.run_to(at(28.0));
    r.assert_walking(t0, at(28.0), FsmState::Walk);
    let v = r.mean_velocity(at(8.0), at(28.0));
    eprintln!("top speed: commanded {TOP_SPEED}, measured {v:.3?} over 20 s");
    assert!(within(v[0], TOP_SPEED, 0.1), "{v:?}");

    // Back to stepping in place, then pushes at random phase and direction.
    r.velocity(0.0, 0.0, 0.0);
    r.run_to(at(36.0));
    // A fixed seed: the same phases every run (lockstep is deterministic up to wall-clock
    // operator timing).
    let mut seed = 0x9e37_79b9_u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % 10_000) as f64 / 10_000.0
    };
    let mut t = 36.0;
    for k in 0..4 {
        // Random phase: up to one stride (0.9 s) late; random direction.
        t += 4.0 + 0.9 * next();
        let angle = std::f64::consts::TAU * next();
        r.run_to(at(t));
        let (fx, fy) = (PUSH_N * angle.cos(), PUSH_N * angle.sin());
        push.publish(&artemis_msgs::SimPush::new("body", [fx, fy, 0.0], 0.1))
            .expect("push");
        eprintln!(
            "push {k}: {PUSH_N} N x 0.1 s at {:.0}°, t {t:.2} s",
            angle.to_degrees()
        );
    }
    t += 5.0;
    r.run_to(at(t));
    r.assert_walking(t0, at(t), FsmState::Walk);
    // The sim's status line counts the pushes it applied.
    let log = r.s.log("sim");
    let applied = log.lines().rev().find_map(|l| {
        l.split("pushes ")
            .nth(1)?
            .split_whitespace()
            .next()?
            .parse::<u32>()
            .ok()
    });
    assert_eq!(applied, Some(4), "pushes applied per the sim: {log}");
}

/// Blind walking over unseen obstacles (Figure 4.8): the `boxes` scene, 40 boxes 2–4 cm high
/// over x in [0.5, 4] m, walked at 0.2 m/s. The controller gets no terrain data; it meets each
/// box as an early touchdown, or as a mid-sole contact the force sensors miss. With the
/// committed configuration 6 of 6 runs crossed in `artemis-box-sweep --scene boxes --runs 6`,
/// and 59 of 64 random 2–4 cm fields (before the Walking column's angular-momentum weight of
/// 1 about x and y, this field felled the robot). A tick or two of difference in when a
/// command takes effect varies the run (docs/LOCOMOTION.md, "Blind walking over the box
/// field", where `artemis-box-sweep` measures other fields and heights the same way).
#[test]
fn walks_blind_across_the_box_field() {
    let _one = ONE_STACK.lock().unwrap_or_else(|e| e.into_inner());
    let course = Course::box_field("boxes");
    let mut r = crossing::start("walkboxes", &course);
    let run = crossing::walk_across(&mut r, &course);
    eprintln!(
        "box field: pelvis at x {:.2} y {:.2} after {} s, |y| up to {:.2} m",
        run.end[0], run.end[1], course.seconds, run.widest_y
    );
    if let Err(why) = run.verdict(&course) {
        panic!("{why}");
    }
}
