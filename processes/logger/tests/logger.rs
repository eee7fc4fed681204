//! The logger process against synthetic publishers on a private bus: attach mid-run, stop with
//! SIGTERM (complete file, no drops, transforms = FK) or SIGKILL (everything up to the last
//! complete chunk).
#![allow(clippy::field_reassign_with_default)]

use artemis_bus::{Bus, BusConfig};
use artemis_log::read::{LogFile, read_file};
use artemis_log::transforms::world_poses;
use artemis_log::{TF_TOPIC, recover};
use artemis_msgs::{
    ControllerStatus, ImuSample, JointCommand, JointState, N_JOINTS, OperatorCommand, SafetyStatus,
    SimGroundTruth,
};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The two tests each run a 1 kHz publisher and a logger; on 2 cores they run one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A scratch file named after `name`, removed when the test ends.
fn tmp(name: &str) -> tempfile::TempPath {
    tempfile::Builder::new()
        .prefix("artemis-logger-test-")
        .suffix(&format!("-{name}"))
        .tempfile()
        .unwrap()
        .into_temp_path()
}

fn q_of(k: u64) -> [f64; N_JOINTS] {
    core::array::from_fn(|i| 0.3 * ((k as f64) * 0.002 + i as f64).sin())
}

fn base_of(k: u64) -> ([f64; 3], [f64; 4]) {
    let yaw = 0.001 * k as f64;
    (
        [0.0005 * k as f64, 0.1, 1.0],
        [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()],
    )
}

/// Publishes like the sim + controller + safety at ~1 kHz until `stop`; `last` is the last
/// joint-state tick sent.
fn publisher(cfg: BusConfig, stop: Arc<AtomicBool>, last: Arc<AtomicU64>) {
    let bus = Bus::open("test_publisher", &cfg).unwrap();
    let mut js = bus.publisher::<JointState>().unwrap();
    let mut gt = bus.publisher::<SimGroundTruth>().unwrap();
    let mut imu = bus.publisher::<ImuSample>().unwrap();
    let mut cmd = bus.publisher::<JointCommand>().unwrap();
    let mut st = bus.publisher::<SafetyStatus>().unwrap();
    let mut cs = bus.publisher::<ControllerStatus>().unwrap();
    let mut op = bus.publisher::<OperatorCommand>().unwrap();
    let mut push = bus.publisher::<artemis_msgs::SimPush>().unwrap();
    let start = Instant::now();
    let mut k = 0u64;
    while !stop.load(Ordering::Relaxed) {
        k += 1;
        let (p, qt) = base_of(k);
        let mut g = SimGroundTruth::default();
        g.base_position = p;
        g.base_quat = qt;
        g.sim_tick = k;
        gt.publish_with_seq(&g, k).unwrap();
        if k.is_multiple_of(2) {
            imu.publish(&ImuSample::default()).unwrap();
        }
        let mut j = JointState::default();
        j.robot_time_ns = k * 1_000_000;
        j.q = q_of(k);
        js.publish_with_seq(&j, k).unwrap();
        last.store(k, Ordering::Relaxed);
        let mut c = JointCommand::default();
        c.source_seq = k;
        c.tau_ff = [1.0; N_JOINTS];
        cmd.publish(&c).unwrap();
        let mut s = SafetyStatus::default();
        s.tick = k;
        st.publish(&s).unwrap();
        let mut c = ControllerStatus::default();
        c.tick = k;
        cs.publish(&c).unwrap();
        if k.is_multiple_of(100) {
            let mut o = OperatorCommand::default();
            o.vx = 0.3;
            op.publish(&o).unwrap();
        }
        if k.is_multiple_of(250) {
            push.publish(&artemis_msgs::SimPush::new("body", [40.0, 0.0, 0.0], 0.15))
                .unwrap();
        }
        // Absolute 1 ms schedule.
        let next = start + Duration::from_micros(1000 * k);
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
}

struct Run {
    child: Child,
    stop: Arc<AtomicBool>,
    last: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
    stderr: mpsc::Receiver<String>,
}

/// Starts the publisher, lets it run `before`, then starts the logger and waits until it is
/// logging.
fn start(tag: &str, out: &Path, extra: &[&str], before: Duration) -> Run {
    let cfg = BusConfig::unique_for_test(tag);
    let stop = Arc::new(AtomicBool::new(false));
    let last = Arc::new(AtomicU64::new(0));
    let thread = {
        let (cfg, stop, last) = (cfg.clone(), stop.clone(), last.clone());
        std::thread::spawn(move || publisher(cfg, stop, last))
    };
    let t0 = Instant::now();
    while last.load(Ordering::Relaxed) == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "publisher did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(before);
    // The deployment setting: the bus thread under SCHED_FIFO (ignored with a warning where
    // not permitted), so a loaded test machine does not starve reception for > 16 ms.
    let mut child = Command::new(env!("CARGO_BIN_EXE_artemis-logger"))
        .arg("--output")
        .arg(out)
        .args(["--rt-priority", "10"])
        .args(extra)
        .env("ARTEMIS_IOX_PREFIX", &cfg.prefix)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let err = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            eprintln!("[logger] {line}");
            let _ = tx.send(line);
        }
    });
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("logger did not report that it is logging");
        if line.contains("logging 8 services") {
            break;
        }
    }
    Run {
        child,
        stop,
        last,
        thread: Some(thread),
        stderr: rx,
    }
}

impl Run {
    fn signal_and_wait(&mut self, sig: Signal) -> std::process::ExitStatus {
        kill(Pid::from_raw(self.child.id() as i32), sig).unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            assert!(Instant::now() < deadline, "logger did not exit after {sig}");
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    fn stop_publisher(&mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap();
        self.last.load(Ordering::Relaxed)
    }
}

/// Sequence numbers on `topic`, checked consecutive. Returns (first, last, count).
fn consecutive(log: &LogFile, topic: &str) -> (u64, u64, u64) {
    let seqs: Vec<u64> = log
        .json(topic)
        .iter()
        .map(|(t, v)| {
            assert_eq!(
                *t,
                v["stamp_ns"].as_u64().unwrap(),
                "{topic}: log time = stamp"
            );
            v["seq"].as_u64().unwrap()
        })
        .collect();
    assert!(!seqs.is_empty(), "{topic}: no messages");
    for w in seqs.windows(2) {
        assert_eq!(
            w[1],
            w[0] + 1,
            "{topic}: gap or reorder between {} and {}",
            w[0],
            w[1]
        );
    }
    (seqs[0], *seqs.last().unwrap(), seqs.len() as u64)
}

#[test]
fn sigterm_finishes_a_complete_file_without_drops_and_transforms_match_fk() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = tmp("term.mcap");
    let mut run = start("logterm", &out, &[], Duration::from_millis(300));
    std::thread::sleep(Duration::from_millis(2500));
    let status = run.signal_and_wait(Signal::SIGTERM);
    let published = run.stop_publisher();
    assert!(status.success(), "{status:?}");
    let lines: Vec<String> = run.stderr.try_iter().collect();
    assert!(lines.iter().any(|l| l.contains("finished")), "{lines:?}");

    let log = read_file(&out).unwrap();
    assert!(log.complete, "{:?}", log.truncated);
    // Every channel has a JSON schema; /tf is foxglove.FrameTransforms.
    assert_eq!(log.channels.len(), 9);
    for c in log.channels.values() {
        assert_eq!(c.schema_encoding, "jsonschema", "{}", c.topic);
        let s: serde_json::Value = serde_json::from_slice(&c.schema).unwrap();
        assert_eq!(s["type"], "object", "{}", c.topic);
    }
    let tf_chan = &log.channels[&log.channel_id(TF_TOPIC).unwrap()];
    assert_eq!(tf_chan.schema_name, "foxglove.FrameTransforms");

    // Attached mid-run, no drops on any channel, counts agree with the summary record.
    let summary = log.metadata(artemis_log::SUMMARY_METADATA).unwrap().clone();
    let (first, last, n) = consecutive(&log, artemis_log::encode::topic::<JointState>());
    assert!(first > 100, "attached mid-run (first tick {first})");
    assert!(last <= published);
    assert!(n > 1500, "{n} joint states in 2.5 s");
    for topic in [
        artemis_log::encode::topic::<JointState>(),
        artemis_log::encode::topic::<SimGroundTruth>(),
        artemis_log::encode::topic::<ImuSample>(),
        artemis_log::encode::topic::<JointCommand>(),
        artemis_log::encode::topic::<SafetyStatus>(),
        artemis_log::encode::topic::<ControllerStatus>(),
        artemis_log::encode::topic::<OperatorCommand>(),
        artemis_log::encode::topic::<artemis_msgs::SimPush>(),
    ] {
        let (f, l, n) = consecutive(&log, topic);
        assert_eq!(n, l - f + 1);
        assert_eq!(summary[&format!("{topic}.count")], n.to_string(), "{topic}");
        assert_eq!(
            summary[&format!("{topic}.first_seq")],
            f.to_string(),
            "{topic}"
        );
        assert_eq!(summary[&format!("{topic}.gaps")], "0", "{topic}");
        assert_eq!(summary[&format!("{topic}.missing")], "0", "{topic}");
    }
    assert!(
        log.attachments
            .iter()
            .any(|(n, _, d)| n == "artemis.urdf" && !d.is_empty())
    );
    // Pushes show up in the log with body, force and duration.
    let pushes = log.json(artemis_log::encode::topic::<artemis_msgs::SimPush>());
    assert!(pushes.len() >= 5, "{} pushes", pushes.len());
    for (_, p) in &pushes {
        assert_eq!(p["body"], "body");
        assert_eq!(p["force"], serde_json::json!([40.0, 0.0, 0.0]));
        assert_eq!(p["duration_s"], 0.15);
        assert_eq!(p["valid"], "ok");
    }

    // Transforms: 100 Hz by default, and each equals FK of the joint state with the same stamp
    // and the ground-truth base pose of the same tick.
    let tf = log.json(TF_TOPIC);
    assert!(
        tf.len() as u64 >= n / 10 - 5 && tf.len() as u64 <= n / 10 + 5,
        "{} transforms",
        tf.len()
    );
    let js: std::collections::HashMap<u64, u64> = log
        .json(artemis_log::encode::topic::<JointState>())
        .iter()
        .map(|(t, v)| (*t, v["seq"].as_u64().unwrap()))
        .collect();
    let model = artemis_model::load_default().unwrap();
    let mut data = artemis_model::Data::new(&model);
    for (t, msg) in tf.iter().step_by(17) {
        let k = js[t];
        let (p, qt) = base_of(k);
        let mut q = model.neutral();
        q[..3].copy_from_slice(&p);
        q[3..7].copy_from_slice(&qt);
        let qj = q_of(k);
        for (i, name) in artemis_msgs::JOINT_NAMES.iter().enumerate() {
            q[7 + model.joint_index(name).unwrap()] = qj[i];
        }
        artemis_model::frames_forward_kinematics(&model, &mut data, &q);
        let poses = world_poses(msg);
        assert_eq!(poses.len(), model.frames.len());
        for (f, frame) in model.frames.iter().enumerate() {
            let got = &poses[&frame.name];
            let want = &data.o_mf[f];
            assert!((got.t - want.t).norm() < 1e-6, "tick {k} {}", frame.name);
            assert!((got.r - want.r).norm() < 1e-6, "tick {k} {}", frame.name);
        }
        let stamp = &msg["transforms"][0]["timestamp"];
        assert_eq!(
            stamp["sec"].as_u64().unwrap() * 1_000_000_000 + stamp["nsec"].as_u64().unwrap(),
            *t
        );
    }
}

#[test]
fn sigkill_loses_at_most_the_open_chunk_and_the_rest_recovers() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = tmp("kill.mcap");
    let flush_ms = 200;
    let mut run = start(
        "logkill",
        &out,
        &["--chunk-kib", "256", "--flush-ms", &flush_ms.to_string()],
        Duration::from_millis(100),
    );
    std::thread::sleep(Duration::from_millis(2000));
    let at_kill = run.last.load(Ordering::Relaxed);
    let status = run.signal_and_wait(Signal::SIGKILL);
    run.stop_publisher();
    assert!(!status.success());

    let log = read_file(&out).unwrap();
    assert!(!log.complete, "no footer after SIGKILL");
    assert!(log.chunks >= 3, "{} complete chunks", log.chunks);
    assert_eq!(
        log.channels.len(),
        9,
        "schemas and channels are written before any chunk"
    );
    // Everything up to the last complete chunk is there, without holes.
    let (_, last, _) = consecutive(&log, artemis_log::encode::topic::<JointState>());
    for topic in [
        artemis_log::encode::topic::<SimGroundTruth>(),
        artemis_log::encode::topic::<JointCommand>(),
        artemis_log::encode::topic::<SafetyStatus>(),
    ] {
        consecutive(&log, topic);
    }
    // A chunk closes at least every flush interval, so the loss is bounded by it (plus the
    // time the kill takes to land).
    assert!(
        at_kill.saturating_sub(last) <= flush_ms + 300,
        "lost {} ticks (last logged {last}, published {at_kill})",
        at_kill - last
    );
    // Recovery rewrites a complete, indexed file with the same messages.
    let fixed = tmp("kill-recovered.mcap");
    let got = recover(&out, &fixed).unwrap();
    let again = read_file(&fixed).unwrap();
    assert!(again.complete);
    assert_eq!(again.messages.len(), got.messages.len());
    assert_eq!(
        again.json(artemis_log::encode::topic::<JointState>()).len(),
        log.json(artemis_log::encode::topic::<JointState>()).len()
    );
}
