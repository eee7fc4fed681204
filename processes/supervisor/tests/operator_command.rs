//! `artemis command` end to end on a private iceoryx2 bus: the daemon publishes the operator
//! set-point at 10 Hz from `up` on (union of the fields set, mode as a level, one sample per
//! re-arm), and the CLI reports what a controller has in force, clamped or refused.
//!
//! The controller is played by a thread of this test (`FakeController`): it edge-detects the
//! mode level, clamps pitch and CoM height and refuses RUN, the way the contract says a
//! controller reports them in `ControllerStatus`.

use artemis_bus::monotonic_ns;
use artemis_bus::{Bus, BusConfig};
use artemis_msgs::{ControllerStatus, FsmState, ModeRequest, OperatorCommand, SetpointField};
use artemis_supervisor::protocol::{CommandOutcome, CommandReport};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

mod common;
use common::{BIN, Sup};

/// The idle profile the set-point tests run under.
const IDLE: &str = "[[process]]\nname = \"idle\"\ncommand = [\"sleep\", \"1000\"]\n";

/// `artemis up` on a private bus; returns once its one process runs.
fn up(name: &str) -> (Sup, BusConfig) {
    let cfg = BusConfig::unique_for_test(name);
    let sup = Sup::up(name, IDLE, &[("ARTEMIS_IOX_PREFIX", &cfg.prefix)]);
    sup.wait_for("the idle process", Duration::from_secs(20), |s| {
        s.processes[0].state == "running"
    });
    (sup, cfg)
}

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A background thread that stops when dropped.
struct Bg {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl Bg {
    fn spawn(f: impl FnOnce(Arc<AtomicBool>) + Send + 'static) -> Bg {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        Bg {
            stop,
            handle: Some(std::thread::spawn(move || f(s))),
        }
    }
}

impl Drop for Bg {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Records every OperatorCommand sample with its arrival time.
fn record(cfg: &BusConfig) -> (Bg, Arc<Mutex<Vec<OperatorCommand>>>) {
    let samples = Arc::new(Mutex::new(Vec::new()));
    let (out, cfg) = (samples.clone(), cfg.clone());
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let bg = Bg::spawn(move |stop| {
        let bus = Bus::open("test-recorder", &cfg).unwrap();
        let mut sub = bus.subscriber::<OperatorCommand>().unwrap();
        // The history sample predates this recorder.
        while sub.receive().unwrap().is_some() {}
        ready_tx.send(()).unwrap();
        while !stop.load(Ordering::SeqCst) {
            while let Some(m) = sub.receive().unwrap() {
                out.lock().unwrap().push(m);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    ready_rx.recv_timeout(Duration::from_secs(10)).unwrap();
    (bg, samples)
}

/// The recorded samples once there are at least `n` (fails after a generous 30 s).
fn wait_for(samples: &Mutex<Vec<OperatorCommand>>, n: usize) -> Vec<OperatorCommand> {
    wait_until(samples, &format!("{n} operator samples"), |v| v.len() >= n)
}

/// The recorded samples once `pred` holds for them (fails after a generous 30 s).
fn wait_until(
    samples: &Mutex<Vec<OperatorCommand>>,
    what: &str,
    pred: impl Fn(&[OperatorCommand]) -> bool,
) -> Vec<OperatorCommand> {
    let t0 = Instant::now();
    loop {
        let got = samples.lock().unwrap().clone();
        if pred(&got) {
            return got;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no {what} in {} samples",
            got.len()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

const PITCH_MAX: f64 = 0.2;
const HEIGHT_RANGE: (f64, f64) = (0.6, 0.9);

/// A controller stand-in at 1 kHz: takes the set fields (clamping pitch and CoM height),
/// edge-detects the mode level, refuses RUN (standing in for a mode a controller refuses; the
/// real one accepts RUN).
fn fake_controller(cfg: &BusConfig) -> Bg {
    let cfg = cfg.clone();
    Bg::spawn(move |stop| {
        let bus = Bus::open("test-controller", &cfg).unwrap();
        let mut sub = bus.subscriber::<OperatorCommand>().unwrap();
        let mut publ = bus.publisher::<ControllerStatus>().unwrap();
        let started = monotonic_ns();
        let mut s = ControllerStatus {
            state: FsmState::Passive.as_u8(),
            ..Default::default()
        };
        s.setpoint_com_height = 0.8;
        s.setpoint_lift_off = 1.0;
        let mut level = ModeRequest::None;
        while !stop.load(Ordering::SeqCst) {
            while let Some(op) = sub.receive().unwrap() {
                if op.header.stamp_ns < started {
                    continue;
                }
                let mode = op.mode_request().unwrap();
                if mode != level {
                    level = mode;
                    if mode == ModeRequest::Run {
                        s.refused_request = mode.as_u8();
                    } else if mode != ModeRequest::None {
                        s.refused_request = 0;
                        let st = FsmState::ALL.iter().find(|s| s.name() == mode.name());
                        s.state = st.unwrap().as_u8();
                    }
                }
                s.clamped = 0;
                for f in SetpointField::ALL {
                    if !op.sets(f) {
                        continue;
                    }
                    let want = op.value(f);
                    let (lo, hi) = match f {
                        SetpointField::Pitch => (-PITCH_MAX, PITCH_MAX),
                        SetpointField::ComHeight => HEIGHT_RANGE,
                        _ => (f64::NEG_INFINITY, f64::INFINITY),
                    };
                    let v = want.clamp(lo, hi);
                    if v != want {
                        s.clamped |= f.bit();
                    }
                    match f {
                        SetpointField::Vx => s.setpoint_velocity[0] = v,
                        SetpointField::Vy => s.setpoint_velocity[1] = v,
                        SetpointField::YawRate => s.setpoint_velocity[2] = v,
                        SetpointField::ComHeight => s.setpoint_com_height = v,
                        SetpointField::Roll => s.setpoint_rpy[0] = v,
                        SetpointField::Pitch => s.setpoint_rpy[1] = v,
                        SetpointField::Yaw => s.setpoint_rpy[2] = v,
                        SetpointField::LiftOff => s.setpoint_lift_off = v,
                    }
                }
            }
            s.tick += 1;
            s.wbc_solves = s.tick;
            s.wbc_solve_time_ns = 400_000;
            publ.publish(&s).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
    })
}

#[test]
fn the_daemon_publishes_the_set_point_at_10_hz_with_its_fields_and_the_mode_level() {
    let (sup, cfg) = up("opcmd");
    let (rec, samples) = record(&cfg);
    // Before any command: neutral samples, published continuously.
    let before = wait_for(&samples, 3);
    for m in &before {
        assert_eq!((m.fields, m.mode_request, m.rearm), (0, 0, 0), "{m:?}");
    }

    // No controller on this bus: the set-point is published anyway, and the CLI says nobody answered.
    let o = sup.cli(&[
        "command", "--height", "0.85", "--mode", "balance", "--roll", "0", "--pitch", "0.1",
        "--yaw", "0",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("no controller status"),
        "{}",
        text(&o)
    );
    let n0 = samples.lock().unwrap().len();
    let after: Vec<OperatorCommand> = wait_for(&samples, n0 + 20)[n0..].to_vec();
    let want = SetpointField::ComHeight.bit()
        | SetpointField::Roll.bit()
        | SetpointField::Pitch.bit()
        | SetpointField::Yaw.bit();
    for m in &after {
        assert_eq!(m.fields, want, "{m:?}");
        assert_eq!(
            (m.com_height, m.roll, m.pitch, m.yaw),
            (0.85, 0.0, 0.1, 0.0)
        );
        assert_eq!(
            m.mode_request(),
            Ok(ModeRequest::Balance),
            "mode is a level"
        );
        assert_eq!(m.rearm, 0);
    }
    // A stream, not one-off sends: consecutive sequence numbers, one period apart by the
    // publisher's stamps. The 10 Hz figure is printed, not asserted (wall time on a loaded
    // machine); load only lengthens periods, so a median under 50 ms would be a flood.
    let mut gaps: Vec<u64> = after
        .windows(2)
        .map(|w| {
            assert_eq!(w[1].header.seq, w[0].header.seq + 1, "a sample was lost");
            w[1].header.stamp_ns - w[0].header.stamp_ns
        })
        .collect();
    gaps.sort();
    let median_ms = gaps[gaps.len() / 2] as f64 * 1e-6;
    eprintln!(
        "median period {median_ms:.1} ms over {} samples",
        after.len()
    );
    assert!(median_ms >= 50.0, "median period {median_ms} ms");

    // A second command adds to the set-point; the mode level stays.
    let o = sup.cli(&["command", "--vx", "0.2", "--pitch", "-0.05"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let m = *samples.lock().unwrap().last().unwrap();
    assert_eq!(m.fields, want | SetpointField::Vx.bit());
    assert_eq!((m.vx, m.pitch, m.com_height), (0.2, -0.05, 0.85));
    assert_eq!(m.mode_request(), Ok(ModeRequest::Balance));

    // A re-arm is one sample with rearm = 1, and its mode request becomes the level.
    let n1 = samples.lock().unwrap().len();
    let o = sup.cli(&["rearm", "--mode", "stand"]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "no safety on this bus: {}",
        text(&o)
    );
    // Until two samples after the re-arm: a second re-arm would be the next one.
    let after: Vec<OperatorCommand> = wait_until(&samples, "samples after the re-arm", |v| {
        v[n1..]
            .iter()
            .position(|m| m.rearm == 1)
            .is_some_and(|i| v.len() - n1 > i + 2)
    })[n1..]
        .to_vec();
    let rearms: Vec<&OperatorCommand> = after.iter().filter(|m| m.rearm == 1).collect();
    assert_eq!(rearms.len(), 1, "exactly one re-arm sample: {after:?}");
    assert_eq!(rearms[0].fields, want | SetpointField::Vx.bit());
    let last = after.last().unwrap();
    assert_eq!(
        (last.rearm, last.mode_request()),
        (0, Ok(ModeRequest::Stand))
    );

    // The status shows what is published.
    let s = sup.status().unwrap();
    let op = s.operator.expect("bus link enabled");
    assert_eq!(op.mode_request, "Stand");
    assert_eq!(op.setpoint.mode.as_deref(), Some("stand"));
    assert_eq!(
        (op.setpoint.vx, op.setpoint.pitch, op.setpoint.com_height),
        (Some(0.2), Some(-0.05), Some(0.85))
    );
    assert_eq!(op.setpoint.lift_off_percentage, None);
    assert!(op.published as usize >= samples.lock().unwrap().len());
    let human = String::from_utf8_lossy(&sup.cli(&["status"]).stdout).into_owned();
    assert!(
        human.contains("operator set-point (published at 10 Hz")
            && human.contains("mode stand, vx 0.2, com_height 0.85, roll 0, pitch -0.05, yaw 0"),
        "{human}"
    );
    drop(rec);
    sup.down();
}

#[test]
fn the_cli_reports_the_set_point_in_force_what_was_clamped_and_a_refused_mode() {
    let (sup, cfg) = up("opctl");
    let _ctl = fake_controller(&cfg);

    let o = sup.cli(&[
        "command", "--mode", "balance", "--height", "0.85", "--roll", "0", "--pitch", "0.1",
        "--yaw", "0",
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(
        out.contains("controller took the command up (state Balance)")
            && out.contains("pitch 0.1 rad")
            && out.contains("com_height 0.85 m")
            && !out.contains("clamped"),
        "{out}"
    );

    // Out of range: clamped by the controller, still accepted, reported requested vs applied.
    let o = sup.cli(&["command", "--pitch", "0.5", "--height", "1.5", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let r: CommandReport = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r.outcome, CommandOutcome::Accepted);
    let c: Vec<(&str, f64, f64)> = r
        .clamped
        .iter()
        .map(|c| (c.field.as_str(), c.requested, c.applied))
        .collect();
    assert_eq!(c, vec![("com_height", 1.5, 0.9), ("pitch", 0.5, 0.2)]);
    assert_eq!(
        r.in_force.as_ref().unwrap().clamped,
        ["com_height", "pitch"]
    );
    let o = sup.cli(&["command", "--pitch", "0.5"]);
    assert!(
        text(&o).contains("clamped pitch: requested 0.5, applied 0.2"),
        "{}",
        text(&o)
    );

    // A mode the controller refuses: exit 3, and the state is unchanged.
    let o = sup.cli(&["command", "--mode", "run", "--vx", "0.3"]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(3), "{out}");
    assert!(
        out.contains("controller refused mode Run") && out.contains("controller state: Balance"),
        "{out}"
    );

    // Status: the behaviour, the set-point in force with the clamped fields, the WBC counters.
    let s = sup.status().unwrap();
    let robot = s.robot.unwrap();
    assert_eq!(robot.controller_state, "Balance");
    let sp = robot.setpoint.unwrap();
    assert_eq!(sp.rpy[1], 0.2);
    assert_eq!(sp.velocity[0], 0.3);
    assert_eq!(sp.clamped, ["com_height", "pitch"]);
    assert_eq!(sp.refused_request.as_deref(), Some("Run"));
    let w = robot.wbc.unwrap();
    // The fake counts one solve per tick of its own wall-clock loop: how many depends on how
    // long the commands above took, so only that they arrive is checked.
    assert!(w.solves > 10 && w.solve_time_ns == 400_000, "{w:?}");
    assert_eq!(s.operator.unwrap().mode_request, "Run");
    let human = String::from_utf8_lossy(&sup.cli(&["status"]).stdout).into_owned();
    assert!(
        human.contains("controller: Balance")
            && human.contains("clamped: com_height, pitch; refused mode Run")
            && human.contains("solves, 0 fallbacks, 0 deadline misses, last solve 0.400 ms"),
        "{human}"
    );
    sup.down();
}

#[test]
fn bad_command_lines_exit_2_naming_the_option_and_help_exits_0() {
    // Refused before any daemon is asked: no run dir needed.
    let cli = |args: &[&str]| {
        Command::new(BIN)
            .args(["--run-dir", "/nonexistent/artemis-run-dir", "command"])
            .args(args)
            .output()
            .unwrap()
    };
    // clap's messages (the command line moved to clap): the option and what is wrong.
    for (args, needle) in [
        (&["--vx", "fast"][..], "'--vx <M/S>': not a number"),
        (&["--pitch", "nan"], "'--pitch <RAD>': not a finite number"),
        (&["--height", "-inf"], "'--height <M>': not a finite number"),
        (&["--vx", "--json"], "'--vx <M/S>': not a number"),
        (
            &["--mode", "jump"],
            "'--mode <MODE>': unknown mode \"jump\"",
        ),
        (&["--mode", "stand", "--roll"], "'--roll <RAD>'"),
        (
            &["--vx", "1", "--vx", "2"],
            "'--vx <M/S>' cannot be used multiple times",
        ),
        (&[], "nothing to command"),
    ] {
        let o = cli(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(needle),
            "{args:?}: {}",
            text(&o)
        );
    }
    let o = cli(&["--help"]);
    assert_eq!(o.status.code(), Some(0));
    let help = String::from_utf8_lossy(&o.stdout);
    for option in [
        "--mode",
        "--vx",
        "--vy",
        "--yaw-rate",
        "--height",
        "--roll",
        "--pitch",
        "--yaw",
        "--lift-off <FRACTION>",
        "--json",
        "exit codes",
    ] {
        assert!(help.contains(option), "{option}: {help}");
    }
    // A good command line without a daemon: operational error, not a usage error.
    let o = cli(&["--mode", "stand"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no supervisor is running"));
}
