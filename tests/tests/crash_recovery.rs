//! The README's crash-recovery flow in real time, through the supervisor, as a lab runs the
//! robot (issue 15): kill the controller, wait 3 s, restart it, re-arm, back to STAND.
//! - On the gantry the killed controller leaves the robot hanging near its standing height,
//!   and the plain flow stands it up again.
//! - Without the gantry the robot collapses; the re-arm is refused with what to do next, and
//!   `artemis reset` puts it back at the stand keyframe, from which the re-arm stands it up.
//!
//! Real time (not lockstep): the pause after the kill is wall time, as at the console.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use artemis_integration::{Record, Stack, binary, repo_root, widened_safety};
use artemis_msgs::{FsmState, SafetyState, SimGroundTruth};

/// The bound on getting back to STAND after the re-arm (the ramp itself is about 2 s).
const STAND_WITHIN: Duration = Duration::from_secs(30);

/// config/launch/sim.toml with the binaries of this build instead of target/release, and
/// safety's liveness limits widened (`widened_safety`): this runs in real time, and a debug
/// controller that has just been restarted can miss its first commands by more than 5 ticks.
/// The flow under test is the kill, the hang or collapse, and the README's re-arm.
fn profile(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(repo_root().join("config/launch/sim.toml")).unwrap();
    let bins = binary("artemis").parent().unwrap().display().to_string();
    let safety_cfg = widened_safety(dir);
    let p = dir.join("sim-test.toml");
    let text = text.replace("target/release", &bins).replace(
        "\"config/safety.toml\"",
        &format!("\"{}\"", safety_cfg.display()),
    );
    std::fs::write(&p, text).unwrap();
    p
}

struct Sup {
    run_dir: PathBuf,
}

impl Sup {
    fn cli(&self, args: &[&str]) -> Output {
        Command::new(binary("artemis"))
            .arg("--run-dir")
            .arg(&self.run_dir)
            .args(args)
            .output()
            .unwrap()
    }
    fn ok(&self, args: &[&str]) -> String {
        let o = self.cli(args);
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            o.status.success(),
            "artemis {args:?} failed: {out}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        out
    }
}

/// What the test watches: the newest ground truth, safety and controller state.
#[derive(Default)]
struct View {
    truth: Option<SimGroundTruth>,
    safety: Option<SafetyState>,
    controller: Option<FsmState>,
    /// Every controller state seen since the last [`View::clear_states`].
    states: Vec<FsmState>,
}

impl View {
    fn clear_states(&mut self) {
        self.states.clear();
    }
}

/// Runs until `pred` holds (fails after `within`, naming `what` and the logs).
fn until(s: &mut Stack, v: &mut View, within: Duration, what: &str, pred: impl Fn(&View) -> bool) {
    let end = Instant::now() + within;
    let mut rec = Record::default();
    while !pred(v) {
        assert!(
            Instant::now() < end,
            "timed out waiting for {what}; last truth {:?}, safety {:?}, controller {:?}\nsupervisor log:\n{}",
            v.truth
                .map(|t| (t.base_position, t.held, t.gantry, t.non_foot_contacts)),
            v.safety,
            v.controller,
            s.log("supervisor")
        );
        s.run_until(Duration::from_millis(20), &mut rec, |_| false);
        if let Some(t) = rec.truth.last() {
            v.truth = Some(*t);
        }
        if let Some(st) = rec.safety.last() {
            v.safety = st.state().ok();
        }
        for c in &rec.controller {
            if let Ok(state) = c.state()
                && v.states.last() != Some(&state)
            {
                v.states.push(state);
            }
        }
        if let Some(c) = rec.controller.last() {
            v.controller = c.state().ok();
        }
        rec = Record::default();
    }
}

/// Pauses `d` of wall time while still draining the bus.
fn pause(s: &mut Stack, v: &mut View, d: Duration) {
    let end = Instant::now() + d;
    until(s, v, d + Duration::from_secs(5), "the pause", |_| {
        Instant::now() >= end
    });
}

fn standing(v: &View) -> bool {
    matches!(v.controller, Some(FsmState::Stand | FsmState::Balance))
        && v.safety == Some(SafetyState::Ok)
}

/// Brings the real-time sim profile up and waits until the robot stands.
fn up(tag: &str) -> (Stack, Sup, View) {
    let mut s = Stack::new(tag);
    let run_dir = s.dir().join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    let profile = profile(&run_dir);
    let (run_dir_s, profile_s) = (run_dir.display().to_string(), profile.display().to_string());
    s.spawn(
        "supervisor",
        "artemis",
        // As every test, on the default scheduler (the profile's SCHED_FIFO is for operators).
        &[
            "--run-dir",
            &run_dir_s,
            "up",
            "--no-realtime",
            "--profile",
            &profile_s,
        ],
    );
    let sup = Sup { run_dir };
    let mut v = View::default();
    until(
        &mut s,
        &mut v,
        Duration::from_secs(120),
        "the robot standing",
        standing,
    );
    (s, sup, v)
}

/// Kill the controller, see safety latch, wait 3 s.
fn kill_and_wait(s: &mut Stack, sup: &Sup, v: &mut View) {
    sup.ok(&["kill", "controller"]);
    until(s, v, Duration::from_secs(10), "HALT_DAMPING", |v| {
        v.safety == Some(SafetyState::HaltDamping)
    });
    pause(s, v, Duration::from_secs(3));
}

/// Restart the controller: PASSIVE, safety still latched.
fn restart(s: &mut Stack, sup: &Sup, v: &mut View) {
    sup.ok(&["restart", "controller"]);
    until(
        s,
        v,
        Duration::from_secs(60),
        "the new controller PASSIVE",
        |v| v.controller == Some(FsmState::Passive),
    );
    assert_eq!(v.safety, Some(SafetyState::HaltDamping));
}

/// Re-arm, reach STAND and the standing height (within 3 cm of `height`) within
/// [`STAND_WITHIN`].
fn rearm_to_stand(s: &mut Stack, sup: &Sup, v: &mut View, height: f64) {
    v.clear_states();
    let t0 = Instant::now();
    sup.ok(&["rearm"]);
    until(s, v, STAND_WITHIN, "STAND after the re-arm", |v| {
        v.states.contains(&FsmState::Stand) && standing(v)
    });
    let state = t0.elapsed().as_secs_f64();
    until(
        s,
        v,
        STAND_WITHIN,
        "the standing height after the re-arm",
        |v| standing(v) && v.truth.is_some_and(|t| t.base_position[2] > height - 0.03),
    );
    eprintln!(
        "STAND {state:.1} s and the standing height {:.1} s after the re-arm",
        t0.elapsed().as_secs_f64()
    );
}

#[test]
fn on_the_gantry_a_killed_controller_leaves_the_robot_hanging_and_the_readme_flow_stands_it_up() {
    let (mut s, sup, mut v) = up("gantry");
    let standing_height = v.truth.expect("ground truth").base_position[2];
    let out = sup.ok(&["gantry", "on"]);
    assert!(out.contains("gantry engaged"), "{out}");
    let status = sup.ok(&["status"]);
    assert!(status.contains("gantry engaged"), "{status}");

    kill_and_wait(&mut s, &sup, &mut v);
    let t = v.truth.unwrap();
    assert_eq!(t.gantry, 1);
    assert!(
        t.base_position[2] > standing_height - 0.15 && t.non_foot_contacts == 0,
        "not hanging near standing height ({standing_height:.3} m): pelvis at {:.3} m, {} links down",
        t.base_position[2],
        t.non_foot_contacts
    );
    assert!(t.gantry_tension > 0.0, "the rope carries nothing: {t:?}");
    eprintln!(
        "3 s after the kill: pelvis at {:.3} m (standing {standing_height:.3} m), rope {:.0} N",
        t.base_position[2], t.gantry_tension
    );

    restart(&mut s, &sup, &mut v);
    rearm_to_stand(&mut s, &sup, &mut v, standing_height);
    sup.ok(&["down"]);
    assert_eq!(s.wait_exit("supervisor", Duration::from_secs(30)), Some(0));
}

#[test]
fn without_the_gantry_the_collapsed_robot_is_reset_and_the_readme_flow_stands_it_up() {
    let (mut s, sup, mut v) = up("reset");
    let out = sup.ok(&["status"]);
    assert!(
        out.contains("gantry released"),
        "the gantry is off by default: {out}"
    );
    kill_and_wait(&mut s, &sup, &mut v);
    let t = v.truth.unwrap();
    assert!(
        t.base_position[2] < 0.6,
        "expected a collapse without the gantry: pelvis at {:.3} m",
        t.base_position[2]
    );
    restart(&mut s, &sup, &mut v);

    // Re-arming a robot on the floor is refused with what to do next.
    let o = sup.cli(&["rearm"]);
    let msg = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{msg}");
    assert!(
        msg.contains("down") && msg.contains("artemis reset") && !msg.contains('?'),
        "{msg}"
    );
    assert_eq!(v.safety, Some(SafetyState::HaltDamping));
    // Into PASSIVE too: the restarted controller's auto_stand would stand it up once safety
    // is OK (it did, and tripped joint_velocity on the floor).
    let o = sup.cli(&["rearm", "--mode", "passive"]);
    assert_eq!(o.status.code(), Some(1));
    pause(&mut s, &mut v, Duration::from_millis(300));
    assert_eq!(
        (v.safety, v.controller),
        (Some(SafetyState::HaltDamping), Some(FsmState::Passive))
    );

    let out = sup.ok(&["reset"]);
    assert!(out.contains("artemis rearm"), "{out}");
    until(
        &mut s,
        &mut v,
        Duration::from_secs(30),
        "the reset robot, held",
        |v| {
            v.truth
                .is_some_and(|t| t.resets == 1 && t.held == 1 && t.base_position[2] > 0.85)
                && v.controller == Some(FsmState::Passive)
        },
    );
    // Safety stays latched through the reset: nothing moves until the operator re-arms.
    pause(&mut s, &mut v, Duration::from_millis(500));
    assert_eq!(v.safety, Some(SafetyState::HaltDamping));
    assert_eq!(v.truth.unwrap().held, 1);

    rearm_to_stand(&mut s, &sup, &mut v, 0.88);
    assert_eq!(v.truth.unwrap().held, 0);
    sup.ok(&["down"]);
    assert_eq!(s.wait_exit("supervisor", Duration::from_secs(30)), Some(0));
}
