//! Terrain scenes with the real process set: the lockstep stack comes up and stands on the
//! `boxes` scene (the sim adds the boxes; the controller is blind to them), and `artemis up
//! --scene` hands the scene to the sim.

use std::time::Duration;

use artemis_integration::{Record, Stack};
use artemis_msgs::{FsmState, SafetyState};

#[test]
fn the_lockstep_stack_comes_up_and_stands_on_the_boxes_scene() {
    let ticks = 2000;
    let mut s = Stack::start_lockstep("scene", ticks, &["--scene", "boxes"]);
    let mut rec = Record::default();
    let last = s.run_until(Duration::from_secs(180), &mut rec, |t| {
        t.header.seq >= ticks
    });
    let log = s.log("sim");
    assert!(last.is_some(), "sim did not reach tick {ticks}: {log}");
    assert!(
        log.contains("scene boxes (config/scenes/boxes.toml, 40 static geoms)"),
        "start-up line names the scene: {log}"
    );
    assert!(
        log.contains("scene boxes tick 1000"),
        "status line names it: {log}"
    );
    let trips: Vec<_> = rec
        .safety
        .iter()
        .filter(|st| st.tick <= ticks && st.state() != Ok(SafetyState::Ok))
        .collect();
    assert!(trips.is_empty(), "safety tripped: {}", trips[0].reason());
    assert!(
        rec.controller
            .iter()
            .any(|c| c.state() == Ok(FsmState::Stand)),
        "{}",
        s.log("controller")
    );
    // Standing on the floor between the boxes: base height as on flat ground.
    let z = rec.truth.last().unwrap().base_position[2];
    assert!(z > 0.8, "base at {z} m: {}", s.log("controller"));
}

#[test]
fn a_missing_or_bad_scene_stops_the_sim_with_an_error_naming_it() {
    let mut s = Stack::new("scene-bad");
    s.spawn("sim", "artemis-sim", &["--lockstep", "--scene", "nosuch"]);
    assert_eq!(s.wait_exit("sim", Duration::from_secs(30)), Some(1));
    let log = s.log("sim");
    assert!(log.contains("config/scenes/nosuch.toml"), "{log}");

    let bad_file = tempfile::Builder::new()
        .prefix("artemis-bad-scene-")
        .suffix(".toml")
        .tempfile()
        .unwrap();
    let bad = bad_file.path();
    std::fs::write(
        bad,
        "[[random_boxes]]\ncount = 0\nx = [1, 2]\ny = [0, 1]\nmax_height = 0.02\nseed = 1\n",
    )
    .unwrap();
    let mut s = Stack::new("scene-bad2");
    s.spawn("sim", "artemis-sim", &["--scene", bad.to_str().unwrap()]);
    assert_eq!(s.wait_exit("sim", Duration::from_secs(30)), Some(1));
    let log = s.log("sim");
    assert!(
        log.contains(bad.to_str().unwrap()) && log.contains("random_boxes[0].count"),
        "{log}"
    );
}
