//! The live Foxglove bridge on a lockstep process set: `artemis up --lockstep` with the
//! `sim-live` profile (sim, safety, controller, artemis-bridge --allow-commands), and Foxglove
//! WebSocket clients from `artemis_integration::foxglove_client`. Checked: the advertised
//! schemas decode every message, joint state and safety status arrive without gaps, /tf at its
//! rate with the estimated base pose, per-client decimation, the robot description, a client
//! that never reads (frames dropped for it, nothing else changes), set-points from a client
//! reaching the controller through the supervisor (clamping reported), and a bridge without
//! --allow-commands refusing them.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use artemis_bus::BusConfig;
use artemis_integration::foxglove_client::{Client, Frame, check_schema};
use artemis_integration::{binary, repo_root};
use artemis_operator::protocol::Status;
use serde_json::json;

const JS: &str = "/artemis/joint_state";
const SAFETY: &str = "/artemis/safety_status";
const CTRL: &str = "/artemis/controller_status";
const GT: &str = "/artemis/sim_ground_truth";
const TF: &str = "/tf";
const DESC: &str = "/robot_description";
const REPORT: &str = "/artemis/bridge/command_report";

struct Up {
    dir: PathBuf,
    prefix: String,
    child: Child,
}

impl Up {
    fn start(tag: &str) -> Up {
        Up::start_with(tag, &["--lockstep"])
    }

    fn start_with(tag: &str, up_args: &[&str]) -> Up {
        let dir = std::env::temp_dir().join(format!("artemis-it-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = BusConfig::unique_for_test(tag);
        // config/launch/sim-live.toml with this build's binaries, on any free port.
        let text =
            std::fs::read_to_string(repo_root().join("config/launch/sim-live.toml")).unwrap();
        let bins = binary("artemis").parent().unwrap().display().to_string();
        let text = text.replace("target/release", &bins).replace(
            r#""--port", "8765""#,
            r#""--port", "0", "--backlog", "4096""#,
        );
        assert!(text.contains(r#""--port", "0""#));
        let profile = dir.join("sim-live-test.toml");
        std::fs::write(&profile, text).unwrap();
        let child = Command::new(binary("artemis"))
            .arg("--run-dir")
            .arg(&dir)
            .args(["up", "--quiet", "--profile"])
            .arg(&profile)
            .args(up_args)
            .current_dir(repo_root())
            .env("ARTEMIS_IOX_PREFIX", &cfg.prefix)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(dir.join("up.out")).unwrap())
            .stderr(std::fs::File::create(dir.join("up.err")).unwrap())
            .spawn()
            .unwrap();
        Up {
            dir,
            prefix: cfg.prefix,
            child,
        }
    }

    fn file(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(name)).unwrap_or_default()
    }

    /// The port the profile's bridge printed (it starts last).
    fn bridge_port(&self) -> u16 {
        let t0 = Instant::now();
        loop {
            if let Some(p) = port_in(&self.file("logs/bridge.log")) {
                return p;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "the bridge printed no port: {}{}",
                self.file("up.err"),
                self.file("logs/bridge.log")
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn status(&self) -> Option<Status> {
        let o = Command::new(binary("artemis"))
            .arg("--run-dir")
            .arg(&self.dir)
            .args(["status", "--json"])
            .output()
            .unwrap();
        serde_json::from_slice(&o.stdout).ok()
    }

    fn wait_for(&self, what: &str, timeout: Duration, f: impl Fn(&Status) -> bool) -> Status {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.status()
                && f(&s)
            {
                return s;
            }
            assert!(
                t0.elapsed() < timeout,
                "timed out waiting for {what}; status {:?}\n{}{}{}",
                self.status(),
                self.file("up.out"),
                self.file("up.err"),
                self.file("logs/bridge.log")
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Up {
    fn drop(&mut self) {
        let _ = Command::new(binary("artemis"))
            .arg("--run-dir")
            .arg(&self.dir)
            .arg("down")
            .output();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(20) {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// The port a bridge printed in `log` ("serving ws://127.0.0.1:PORT").
fn port_in(log: &str) -> Option<u16> {
    let i = log.rfind("serving ws://127.0.0.1:")? + "serving ws://127.0.0.1:".len();
    log[i..]
        .split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

fn seqs(frames: &[Frame], topic: &str) -> Vec<u64> {
    frames
        .iter()
        .filter(|f| f.topic == topic)
        .map(|f| f.msg["seq"].as_u64().unwrap())
        .collect()
}

/// Jumps forward by more than one.
fn gaps(s: &[u64]) -> usize {
    s.windows(2).filter(|w| w[1] > w[0] + 1).count()
}

fn stamps(frames: &[Frame], topic: &str) -> Vec<u64> {
    frames
        .iter()
        .filter(|f| f.topic == topic)
        .map(|f| f.msg["stamp_ns"].as_u64().unwrap())
        .collect()
}

/// Mean rate of stamped messages, Hz.
fn rate(stamps: &[u64]) -> f64 {
    assert!(stamps.len() > 2, "{} messages", stamps.len());
    (stamps.len() - 1) as f64 / ((stamps[stamps.len() - 1] - stamps[0]) as f64 * 1e-9)
}

#[test]
fn foxglove_clients_watch_and_drive_a_lockstep_process_set_through_the_bridge() {
    let up = Up::start("bridge");
    up.wait_for("the stack standing", Duration::from_secs(120), |s| {
        s.robot
            .as_ref()
            .is_some_and(|r| ["Stand", "Balance"].contains(&r.controller_state.as_str()))
    });
    let port = up.bridge_port();
    let log = up.file("logs/bridge.log");
    assert!(log.contains("commands on"), "{log}");

    // A: everything it checks, at full rate. B: joint state decimated to 50 Hz on request.
    let mut a = Client::connect(port, &[JS, SAFETY, CTRL, GT, TF, DESC, REPORT]);
    let caps = a.server_info["capabilities"].as_array().unwrap().clone();
    assert!(caps.contains(&json!("clientPublish")), "{caps:?}");
    assert!(caps.contains(&json!("parameters")), "{caps:?}");
    assert_eq!(a.channels[TF].schema_name, "foxglove.FrameTransforms");
    assert_eq!(a.channels[JS].schema_name, "artemis.JointState");
    // Lockstep runs several times faster than real time: A takes the two checked for gaps at
    // full rate and the controller status and ground truth at 100 Hz (its own request).
    a.set_parameters(json!([
        {"name": "bridge/max_hz/artemis/controller_status", "type": "float64", "value": 100.0},
        {"name": "bridge/max_hz/artemis/sim_ground_truth", "value": 100}
    ]));
    let mut b = Client::connect(port, &[JS]);
    b.set_parameters(
        json!([{"name": "bridge/max_hz/artemis/joint_state", "type": "float64", "value": 50.0}]),
    );
    let _ = b.read_for(Duration::from_millis(300));
    assert_eq!(b.parameters["bridge/max_hz/artemis/joint_state"], 50.0);
    a.subscribe(&[JS, SAFETY, CTRL, GT, TF, DESC, REPORT]);
    b.subscribe(&[JS]);

    // C never reads: its frames pile up in the bridge's queue for it and are dropped there.
    let mut c = Client::connect(port, &[JS, SAFETY, CTRL, GT, TF]);
    c.subscribe(&[JS, SAFETY, CTRL, GT, TF]);

    let t_read = Duration::from_secs(6);
    let t0 = Instant::now();
    let mut fa = Vec::new();
    let mut fb = Vec::new();
    // Both read in turns, each for short slices, so neither falls behind.
    while t0.elapsed() < t_read {
        fa.extend(a.read_for(Duration::from_millis(20)));
        fb.extend(b.read_for(Duration::from_millis(5)));
    }
    // Ground truth over the window in which C did not read.
    let gt: Vec<&Frame> = fa.iter().filter(|f| f.topic == GT).collect();
    let (gt_before, gt_after) = (&gt[0].msg, &gt[gt.len() - 1].msg);

    // Every message decodes against the schema advertised for its channel.
    for f in fa.iter().chain(&fb) {
        if let Err(e) = check_schema(&a.channels[&f.topic].schema, &f.msg, &f.topic) {
            panic!("{e}");
        }
    }
    // The robot description, latched, is the URDF.
    let desc: Vec<&Frame> = fa.iter().filter(|f| f.topic == DESC).collect();
    assert_eq!(desc.len(), 1);
    assert!(desc[0].msg["data"].as_str().unwrap().contains("<robot"));
    // Also as the parameter Foxglove's URDF layer can read.
    a.get_parameters(&["/robot_description"]);
    let _ = a.read_for(Duration::from_millis(500));
    assert!(
        a.parameters["/robot_description"]
            .as_str()
            .is_some_and(|u| u.contains("<robot")),
        "{:?}",
        a.parameters.keys().collect::<Vec<_>>()
    );

    // Joint state and safety status: every sample, in order, at the sim's 1 kHz of sim time.
    let js = seqs(&fa, JS);
    let sf = seqs(&fa, SAFETY);
    assert!(js.len() > 200, "{} joint states in {t_read:?}", js.len());
    assert_eq!(gaps(&js), 0, "joint state gaps for a reading client");
    assert_eq!(gaps(&sf), 0, "safety status gaps for a reading client");
    let robot_t: Vec<u64> = fa
        .iter()
        .filter(|f| f.topic == JS)
        .map(|f| f.msg["robot_time_ns"].as_u64().unwrap())
        .collect();
    let sim_hz = rate(&robot_t);
    assert!(
        (sim_hz - 1000.0).abs() < 1.0,
        "joint state at {sim_hz} Hz of sim time"
    );
    let wall_js = rate(&stamps(&fa, JS));

    // /tf: at most its 50 Hz (by the joint states' stamps), the estimated base pose at the root.
    let tf: Vec<&Frame> = fa.iter().filter(|f| f.topic == TF).collect();
    let tf_t: Vec<u64> = tf
        .iter()
        .map(|f| {
            let t = &f.msg["transforms"][0]["timestamp"];
            t["sec"].as_u64().unwrap() * 1_000_000_000 + t["nsec"].as_u64().unwrap()
        })
        .collect();
    let tf_hz = rate(&tf_t);
    assert!(
        tf_hz <= 52.0 && tf_hz >= (45.0f64).min(0.5 * wall_js),
        "/tf at {tf_hz} Hz (joint states at {wall_js} Hz of wall time)"
    );
    let root = &tf.last().unwrap().msg["transforms"][0];
    assert_eq!(root["parent_frame_id"], "world");
    let z = root["translation"]["z"].as_f64().unwrap();
    assert!(
        (0.6..1.2).contains(&z),
        "root at z {z}: not the estimated base"
    );
    let n_frames = tf[0].msg["transforms"].as_array().unwrap().len();
    assert!(n_frames > 20, "{n_frames} transforms");

    // B: decimated to 50 Hz on its own request while A got every sample.
    let b_hz = rate(&stamps(&fb, JS));
    assert!(
        b_hz <= 52.0 && b_hz > 0.5 * 50.0f64.min(wall_js),
        "B at {b_hz} Hz"
    );

    // The client that never read did not hold the process set back: the sim kept stepping in
    // lockstep with the controller's and safety's answers. A miss is a lockstep wait that timed
    // out; a blocked subscriber would miss every tick, while a process descheduled on this
    // loaded 2-core machine misses one now and then, so allow 1 % (measured: BENCHMARKS.md).
    let ticks = gt_after["sim_tick"].as_u64().unwrap() - gt_before["sim_tick"].as_u64().unwrap();
    let misses = |k: &str| gt_after[k].as_u64().unwrap() - gt_before[k].as_u64().unwrap();
    assert!(ticks > 1000, "{ticks} sim ticks while C stalled");
    assert!(
        100 * (misses("controller_misses") + misses("safety_misses")) <= ticks,
        "{} controller and {} safety misses in {ticks} ticks",
        misses("controller_misses"),
        misses("safety_misses")
    );
    // Reading now, C finds what the bridge kept for it: the newest frames, the rest dropped.
    let fc = c.read_for(Duration::from_millis(1500));
    let cjs = seqs(&fc, JS);
    assert!(!cjs.is_empty());
    assert!(
        gaps(&cjs) > 0 || cjs.len() < js.len() / 2,
        "the stalled client got {} joint states without gaps (A got {})",
        cjs.len(),
        js.len()
    );
    eprintln!(
        "bridge test: A {} joint states ({wall_js:.0} Hz wall, {sim_hz:.1} Hz sim), {} safety, /tf {tf_hz:.1} Hz; B {b_hz:.1} Hz; {ticks} ticks, {} + {} misses; stalled C then read {} joint states with {} gaps",
        js.len(),
        sf.len(),
        misses("controller_misses"),
        misses("safety_misses"),
        cjs.len(),
        gaps(&cjs)
    );
    drop(c);

    // Commands: a set-point published on the client channel reaches the controller through the
    // supervisor; vx beyond its limit is clamped and reported.
    a.advertise(7, "/artemis/operator/setpoint");
    std::thread::sleep(Duration::from_millis(200));
    a.publish(7, &json!({"com_height": 0.8, "vx": 3.0}));
    let mut report = None;
    let st = a.read_until(Duration::from_secs(30), |f| {
        if f.topic == REPORT {
            report = Some(f.clone());
        }
        f.topic == CTRL
            && (f.msg["setpoint_com_height"].as_f64().unwrap() - 0.8).abs() < 1e-9
            && f.msg["clamped_names"].as_str().unwrap_or("").contains("vx")
    });
    assert!((st.msg["setpoint_velocity"][0].as_f64().unwrap() - 2.1).abs() < 1e-9);
    let rep = match report {
        Some(r) => r,
        None => a.read_until(Duration::from_secs(10), |f| f.topic == REPORT),
    };
    assert_eq!(rep.msg["ok"], true, "{}", rep.msg);
    let clamped = &rep.msg["command"]["clamped"][0];
    assert_eq!(clamped["field"], "vx", "{}", rep.msg);
    assert_eq!(clamped["requested"], 3.0);
    assert_eq!(clamped["applied"], 2.1);
    // The supervisor holds it like any `artemis command`.
    let s = up.status().unwrap();
    let op = s.operator.unwrap().setpoint;
    assert_eq!((op.com_height, op.vx), (Some(0.8), Some(3.0)));
    // A re-arm without the confirmation is refused and says why.
    a.advertise(8, "/artemis/operator/rearm");
    std::thread::sleep(Duration::from_millis(200));
    a.publish(8, &json!({"mode": "stand"}));
    let _ = a.read_for(Duration::from_millis(500));
    assert!(
        a.statuses
            .iter()
            .any(|(_, m)| m.contains("needs \"confirm\"")),
        "{:?}",
        a.statuses
    );
    // A bad key is refused, naming it.
    a.publish(7, &json!({"vX": 0.1}));
    let _ = a.read_for(Duration::from_millis(500));
    assert!(
        a.statuses.iter().any(|(_, m)| m.contains("\"vX\"")),
        "{:?}",
        a.statuses
    );

    // A second bridge without --allow-commands on the same set: publishing is refused.
    let dir = up.dir.join("bridge2");
    std::fs::create_dir_all(&dir).unwrap();
    let mut b2 = Command::new(binary("artemis-bridge"))
        .args(["--port", "0", "--run-dir"])
        .arg(&up.dir)
        .current_dir(repo_root())
        .env("ARTEMIS_IOX_PREFIX", &up.prefix)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join("err")).unwrap())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let port2 = loop {
        let log = std::fs::read_to_string(dir.join("err")).unwrap_or_default();
        if let Some(p) = port_in(&log) {
            assert!(log.contains("commands off"), "{log}");
            break p;
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "{log}");
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut d = Client::connect(port2, &[CTRL]);
    let caps = d.server_info["capabilities"].as_array().unwrap().clone();
    assert!(!caps.contains(&json!("clientPublish")), "{caps:?}");
    d.subscribe(&[CTRL]);
    d.advertise(1, "/artemis/operator/setpoint");
    d.publish(1, &json!({"com_height": 0.75}));
    let fd = d.read_for(Duration::from_secs(2));
    assert!(
        d.statuses
            .iter()
            .any(|(l, m)| *l == 2 && m.contains("clientPublish")),
        "{:?}",
        d.statuses
    );
    // Nothing reached the controller.
    let last = fd.iter().rev().find(|f| f.topic == CTRL).expect("status");
    assert!((last.msg["setpoint_com_height"].as_f64().unwrap() - 0.8).abs() < 1e-9);
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(b2.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    );
    let _ = b2.wait();

    let s = up.status().unwrap();
    assert_eq!(s.safety.unwrap().state, "OK");
}

/// CPU time (utime + stime) of process `pid`, s.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    // Fields 14 and 15 of stat (utime, stime) are 11 and 12 after the state field.
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    ticks / 100.0
}

fn percentile(v: &mut [u64], p: f64) -> u64 {
    v.sort_unstable();
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Tick timing seen on the bus (not through the bridge): the sim's joint-state period and the
/// controller's compute time, over `d`.
fn bus_timing(prefix: &str, d: Duration) -> String {
    use artemis_msgs::{ControllerStatus, JointState};
    let bus = artemis_bus::Bus::open_recorder("bench", &BusConfig::with_prefix(prefix)).unwrap();
    let mut js = bus.subscriber::<JointState>().unwrap();
    let mut cs = bus.subscriber::<ControllerStatus>().unwrap();
    let (mut periods, mut compute, mut last) = (Vec::new(), Vec::new(), None);
    let t0 = Instant::now();
    while t0.elapsed() < d {
        while let Ok(Some(m)) = js.receive() {
            if let Some(l) = last {
                periods.push(m.header.stamp_ns - l);
            }
            last = Some(m.header.stamp_ns);
        }
        while let Ok(Some(m)) = cs.receive() {
            compute.push(m.tick_time_ns);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let n = periods.len();
    format!(
        "sim period p50 {:.3} ms p99 {:.3} ms max {:.3} ms ({} ticks); controller tick p50 {:.1} µs p99 {:.1} µs",
        percentile(&mut periods, 0.5) as f64 * 1e-6,
        percentile(&mut periods, 0.99) as f64 * 1e-6,
        percentile(&mut periods, 1.0) as f64 * 1e-6,
        n,
        percentile(&mut compute, 0.5) as f64 * 1e-3,
        percentile(&mut compute, 0.99) as f64 * 1e-3,
    )
}

/// What the shipped layout shows (the 3D panel, plots, state transitions, raw safety).
const VIEWER_TOPICS: [&str; 5] = [JS, SAFETY, CTRL, GT, TF];

/// Reading clients for `d`, each subscribed to [`VIEWER_TOPICS`] at full rate; returns their
/// joint-state latencies (bus stamp to frame read), ns.
fn readers(port: u16, n: usize, d: Duration) -> Vec<std::thread::JoinHandle<Vec<u64>>> {
    (0..n)
        .map(|_| {
            std::thread::spawn(move || {
                let mut c = Client::connect(port, &VIEWER_TOPICS);
                c.subscribe(&VIEWER_TOPICS);
                let _ = c.read_for(Duration::from_millis(500));
                c.read_for(d)
                    .iter()
                    .filter(|f| f.topic == JS)
                    .map(|f| f.received_ns - f.msg["stamp_ns"].as_u64().unwrap())
                    .collect::<Vec<u64>>()
            })
        })
        .collect()
}

fn safety_line(up: &Up) -> String {
    let s = up.status().unwrap().safety.unwrap();
    match s.last_trip {
        Some(t) => format!(
            "safety {} (last trip {} at tick {}: {})",
            s.state, t.check, t.tick, t.reason
        ),
        None => format!("safety {}", s.state),
    }
}

/// The figures of docs/BENCHMARKS.md "Foxglove bridge": real time (not lockstep), the bridge's
/// CPU share and latency with 1 and 3 reading clients, and the sim's and controller's timing
/// (seen on the bus, not through the bridge) without a client, with readers and with a client
/// that never reads. Prints; asserts nothing about timing.
/// `cargo test --release -p artemis-integration --test bridge -- --ignored --nocapture`;
/// with `ARTEMIS_BENCH_REALTIME=1` the processes get the profile's real-time settings (as on the
/// robot: control processes SCHED_FIFO, the bridge on the normal scheduler), where permitted.
#[test]
#[ignore = "benchmark: prints figures, run by hand"]
fn bridge_benchmark() {
    let realtime = std::env::var_os("ARTEMIS_BENCH_REALTIME").is_some();
    let up = Up::start_with(
        "bridgebench",
        if realtime { &[] } else { &["--no-realtime"] },
    );
    let s = up.wait_for("balance", Duration::from_secs(120), |s| {
        s.robot
            .as_ref()
            .is_some_and(|r| r.controller_state == "Balance")
    });
    let pid = s
        .processes
        .iter()
        .find(|p| p.name == "bridge")
        .and_then(|p| p.pid)
        .unwrap();
    let port = up.bridge_port();
    let w = Duration::from_secs(20);
    let cpu = |f: &dyn Fn() -> String| {
        let (c0, t0) = (cpu_s(pid), Instant::now());
        let out = f();
        let c = 100.0 * (cpu_s(pid) - c0) / t0.elapsed().as_secs_f64();
        format!("bridge CPU {c:.1} %; {out}")
    };
    println!("no client: {}", cpu(&|| bus_timing(&up.prefix, w)));
    println!("{}", safety_line(&up));
    for n in [1, 3] {
        let lat = std::sync::Mutex::new(Vec::new());
        let line = cpu(&|| {
            let hs = readers(port, n, w);
            let t = bus_timing(&up.prefix, w);
            *lat.lock().unwrap() = hs.into_iter().flat_map(|h| h.join().unwrap()).collect();
            t
        });
        let mut l = lat.into_inner().unwrap();
        println!(
            "{n} reading client(s): {line}; joint state bus stamp → frame read p50 {:.2} ms p99 {:.2} ms max {:.2} ms ({} frames)",
            percentile(&mut l, 0.5) as f64 * 1e-6,
            percentile(&mut l, 0.99) as f64 * 1e-6,
            percentile(&mut l, 1.0) as f64 * 1e-6,
            l.len()
        );
        println!("{}", safety_line(&up));
    }
    // A client that subscribes to what the layout shows and never reads.
    let mut slow = Client::connect(port, &VIEWER_TOPICS);
    slow.subscribe(&VIEWER_TOPICS);
    std::thread::sleep(Duration::from_secs(3));
    println!("stalled client: {}", cpu(&|| bus_timing(&up.prefix, w)));
    drop(slow);
    println!("{}", safety_line(&up));
}
