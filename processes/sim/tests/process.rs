//! The real `artemis-sim` binary in lockstep, with this test acting as controller and safety.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::{
    AppliedMode, CommandMode, JointCommand, JointState, LayoutTag, Message, SafetyState,
    SafetyStatus, SimGroundTruth,
};

fn model_file(tag: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("artemis_sim_test_{tag}_{}.xml", std::process::id()));
    std::fs::write(&p, artemis_sim::testing::mini_robot_mjcf()).unwrap();
    p
}

fn sim_command(model: &std::path::Path, prefix: &str, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_artemis-sim"));
    c.arg("--model")
        .arg(model)
        .args(["--bus-prefix", prefix, "--status-every", "0"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

#[test]
fn lockstep_sim_process_follows_the_controller_tick_by_tick() {
    let cfg = BusConfig::unique_for_test("simproc");
    let bus = Bus::open("test_peer", &cfg).unwrap();
    let mut js_sub = bus.subscriber::<JointState>().unwrap();
    let js_wake = bus.wakeup::<JointState>().unwrap();
    let mut gt_sub = bus.subscriber::<SimGroundTruth>().unwrap();
    let mut cmd_pub = bus.publisher::<JointCommand>().unwrap();
    let mut st_pub = bus.publisher::<SafetyStatus>().unwrap();

    let model = model_file("ls");
    let mut child = sim_command(
        &model,
        &cfg.prefix,
        &["--lockstep", "--max-ticks", "300", "--wait-ms", "500"],
    )
    .spawn()
    .unwrap();

    let mut cmd = JointCommand::default();
    cmd.set_mode(CommandMode::Damping);
    let mut st = SafetyStatus::default();
    st.set_state(SafetyState::Ok);
    let mut last = 0;
    let mut gt = None;
    let t0 = Instant::now();
    while last < 300 && t0.elapsed() < Duration::from_secs(60) {
        js_wake.wait_timeout(Duration::from_millis(100)).unwrap();
        while let Some(js) = js_sub.receive().unwrap() {
            assert_eq!(js.header.seq, last + 1, "every tick is published, in order");
            last = js.header.seq;
            cmd.source_seq = last;
            cmd_pub.publish(&cmd).unwrap();
            st.tick = last;
            st.heartbeat += 1;
            st_pub.publish(&st).unwrap();
        }
        // Read ground truth while the sim runs: samples of a publisher that has gone are lost.
        gt = gt_sub.latest().unwrap().or(gt);
    }
    assert_eq!(last, 300);
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    let gt: SimGroundTruth = gt.expect("ground truth");
    assert!(gt.header.seq >= 299, "{}", gt.header.seq);
    // Ground truth of tick k reports what was applied during tick k−1: our damping command,
    // never the sim's own fallback.
    assert_eq!(gt.applied_mode(), Ok(AppliedMode::Damping));
    assert_eq!(gt.controller_misses, 0);
    assert_eq!(gt.fallback_damping_ticks, 0);
    let _ = std::fs::remove_file(model);
}

#[test]
fn sim_refuses_a_peer_with_another_layout_and_says_why() {
    let cfg = BusConfig::unique_for_test("simlayout");
    let bus = Bus::open("skewed_peer", &cfg).unwrap();
    let skewed = JointCommand::LAYOUT.with_hash(JointCommand::LAYOUT.hash() ^ 1);
    let _p = bus.publisher_with_layout::<JointCommand>(skewed).unwrap();
    let model = model_file("layout");
    let out = sim_command(&model, &cfg.prefix, &["--lockstep", "--max-ticks", "5"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("artemis/joint_command"), "{stderr}");
    assert!(
        stderr.contains(&JointCommand::LAYOUT.to_string()),
        "{stderr}"
    );
    assert!(stderr.contains(&skewed.to_string()), "{stderr}");
    assert_eq!(LayoutTag::parse(&skewed.to_string()), Some(skewed));
    let _ = std::fs::remove_file(model);
}

#[test]
fn bad_arguments_are_clear_errors() {
    let out = Command::new(env!("CARGO_BIN_EXE_artemis-sim"))
        .args(["--fault-error-byte", "left_knee:10:1"])
        .output()
        .unwrap();
    // A usage error (clap): exit 2, naming the option (was 1 before the move to clap).
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--fault-error-byte") && err.contains("unknown joint \"left_knee\""),
        "{err}"
    );
}
