//! Replay of a synthetic standing run recorded the way the controller process assembles its
//! inputs: the fresh controller reproduces every logged command exactly, and a perturbed
//! command is found at its tick.
#![allow(clippy::field_reassign_with_default)]

use artemis_control::{Controller, ControllerConfig, JointCommandOut, inputs as rules};
use artemis_log::{LogWriter, WriterOptions};
use artemis_msgs::{
    ImuSample, JointCommand, JointState, ModeRequest, OperatorCommand, SafetyStatus,
};
use artemis_replay::replay;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn controller() -> Controller {
    let mut cfg = ControllerConfig::from_file(repo().join("config/controller.toml")).unwrap();
    cfg.urdf = repo().join(&cfg.urdf).display().to_string();
    cfg.actuators = repo().join(&cfg.actuators).display().to_string();
    let model = artemis_model::Model::load(&cfg.urdf, &cfg.actuators).unwrap();
    Controller::new(model, cfg).unwrap()
}

/// Records `n` lockstep ticks: IMU (every 2nd tick), joint state k, the controller's command
/// for k (computed here exactly as processes/controller does), then safety status k. An
/// operator STAND request arrives at tick 50. `perturb` adds 1e-3 N·m to tau_ff[0] of one
/// logged command.
fn record(path: &Path, n: u64, perturb: Option<u64>) {
    let mut w =
        LogWriter::create(path, &WriterOptions::default(), None, 0, BTreeMap::new()).unwrap();
    let mut c = controller();
    let mut out = JointCommandOut::default();
    let mut stamp = 1_000_000_000u64;
    let mut next = || {
        stamp += 1000;
        stamp
    };
    let mut imu_last: Option<ImuSample> = None;
    let mut safety: Option<SafetyStatus> = None;
    for k in 1..=n {
        let t = k as f64 * 1e-3;
        if k % 2 == 1 {
            let mut imu = ImuSample::default();
            imu.header.seq = k / 2 + 1;
            imu.header.stamp_ns = next();
            imu.robot_time_ns = k * 1_000_000;
            imu.accel = [0.0, 0.0, 9.81];
            imu.quat = [0.0, 0.0, 0.0, 1.0];
            w.imu(&imu).unwrap();
            imu_last = Some(imu);
        }
        let mut op = None;
        if k == 50 {
            let mut o = OperatorCommand::default();
            o.header.seq = 1;
            o.header.stamp_ns = next();
            o.set_mode_request(ModeRequest::Stand);
            w.operator_command(&o).unwrap();
            op = Some(o);
        }
        let mut js = JointState::default();
        js.header.seq = k;
        js.header.stamp_ns = next();
        js.robot_time_ns = k * 1_000_000;
        for i in 0..js.q.len() {
            js.q[i] = 0.05 * (t * (1.0 + i as f64)).sin();
            js.dq[i] = 0.05 * (1.0 + i as f64) * (t * (1.0 + i as f64)).cos();
            js.tau[i] = 0.1 * i as f64;
        }
        js.toe_force = [100.0, 100.0];
        js.heel_force = [80.0, 80.0];
        w.joint_state(&js).unwrap();
        // The controller process's input assembly (the operator command was stamped before
        // this joint state, safety status k − 1 is the newest usable one).
        let mut tick_op = rules::TickOperator::default();
        if let Some(o) = &op {
            tick_op.apply(o).unwrap();
        }
        let inputs = rules::tick_inputs(
            &js,
            imu_last.as_ref(),
            imu_last.map_or([0.0, 0.0, 0.0, 1.0], |i| i.quat),
            safety.as_ref(),
            tick_op,
        );
        c.tick(&inputs, &mut out);
        let mut cmd = JointCommand::default();
        cmd.header.seq = k;
        cmd.header.stamp_ns = next();
        cmd.source_seq = k;
        cmd.q_des = out.q_des;
        cmd.dq_des = out.dq_des;
        cmd.tau_ff = out.tau_ff;
        cmd.kp = out.kp;
        cmd.kd = out.kd;
        cmd.set_mode(out.mode);
        if perturb == Some(k) {
            cmd.tau_ff[0] += 1e-3;
        }
        w.joint_command(&cmd).unwrap();
        let mut s = SafetyStatus::default();
        s.header.seq = k;
        s.header.stamp_ns = next();
        s.tick = k;
        w.safety_status(&s).unwrap();
        safety = Some(s);
    }
    let sum = w.summary();
    w.finish(&sum).unwrap();
}

/// A scratch file named after `name`, removed when the test ends.
fn tmp(name: &str) -> tempfile::TempPath {
    tempfile::Builder::new()
        .prefix("artemis-replay-test-")
        .suffix(&format!("-{name}"))
        .tempfile()
        .unwrap()
        .into_temp_path()
}

#[test]
fn replay_of_a_standing_run_reproduces_the_logged_commands() {
    let p = tmp("stand.mcap");
    record(&p, 1500, None);
    let log = artemis_log::read::read_file(&p).unwrap();
    let mut c = controller();
    let r = replay(&log, &mut c, 1e-9).unwrap();
    print!("{}", r.table());
    assert_eq!(r.ticks, 1500);
    assert!(r.matches(), "{}", r.table());
    // The run did something: STAND with gains, not just zeros.
    assert_eq!(c.state(), artemis_control::FsmState::Stand);
    let kp: Vec<f64> = log
        .json(artemis_log::encode::topic::<JointCommand>())
        .last()
        .map(|(_, v)| serde_json::from_value(v["kp"].clone()).unwrap())
        .unwrap();
    assert!(kp.iter().any(|k| *k > 0.0));
}

#[test]
fn a_perturbed_command_is_found_at_its_tick() {
    let p = tmp("perturbed.mcap");
    record(&p, 800, Some(700));
    let log = artemis_log::read::read_file(&p).unwrap();
    let r = replay(&log, &mut controller(), 1e-9).unwrap();
    assert!(!r.matches());
    let (name, tau) = r.fields[2];
    assert_eq!(name, "tau_ff");
    assert_eq!(tau.first_over, Some(700));
    assert_eq!(tau.ticks_over, 1);
    assert_eq!(tau.worst, Some((700, 0)));
    assert!((tau.max_abs - 1e-3).abs() < 1e-9);
    assert_eq!(r.fields[0].1.ticks_over, 0);
}
