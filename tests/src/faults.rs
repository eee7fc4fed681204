//! The fault matrix behind `tools/fault-matrix` (docs/RELIABILITY.md): every fault against the
//! lockstep process set (latency in sim ticks) or, for the hardware faults, against the device
//! emulators ([`crate::hw_rig`], latency in wall ms). Each row says what safe state it expects
//! and what it saw; a row passes only when they agree and the trip names the expected rule.
//!
//! Latency: for controller liveness and command faults, the halt latency of docs/SAFETY.md
//! (`trip_tick − last_valid_command_seq`); for the other lockstep faults, the trip tick minus the
//! tick the fault began; for safety death, the first sim tick of fallback damping minus the tick
//! safety was killed; on the emulators, wall time from the fault to both chains damping.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use artemis_msgs::{AppliedMode, FsmState, SafetyState, SafetyStatus};
use nix::sys::signal::Signal;

use crate::hw_rig::{Rig, torque_enable};
use crate::{Record, Stack, binary, repo_root};

/// Wall-clock bound of one lockstep run (a timeout, not a goal: the machine may be loaded).
const TIMEOUT: Duration = Duration::from_secs(600);
/// Tick at which lockstep faults start: the controller has ramped to the standing posture.
pub const FAULT_AT: u64 = 2500;

/// One line of the matrix.
#[derive(Debug, Clone)]
pub struct Row {
    /// The fault's name (what `--only` matches).
    pub fault: &'static str,
    /// The safe state it must end in.
    pub expected: String,
    /// The state it ended in.
    pub observed: String,
    /// The trip reason (rule code and message), or what refused.
    pub reason: String,
    /// Latency, with its unit.
    pub latency: String,
    /// Observed as expected, and the reason is the expected one.
    pub pass: bool,
}

/// A fault of the matrix.
pub struct Fault {
    /// Name, e.g. `controller-sigkill`.
    pub name: &'static str,
    /// What is done.
    pub what: &'static str,
    /// Runs it.
    pub run: fn(&'static str) -> Row,
}

/// Every fault, in table order.
pub fn all() -> Vec<Fault> {
    vec![
        Fault {
            name: "controller-sigkill",
            what: "SIGKILL the controller (lockstep)",
            run: controller_sigkill,
        },
        Fault {
            name: "controller-sigstop",
            what: "SIGSTOP the controller (lockstep)",
            run: controller_sigstop,
        },
        Fault {
            name: "controller-nan",
            what: "the controller commands a NaN torque (lockstep)",
            run: controller_nan,
        },
        Fault {
            name: "controller-garbage",
            what: "the controller's commands are random bits (lockstep)",
            run: controller_garbage,
        },
        Fault {
            name: "layout-peer",
            what: "a peer with another message layout joins the running set",
            run: layout_peer,
        },
        Fault {
            name: "layout-controller",
            what: "the controller starts against a service of another layout",
            run: layout_controller,
        },
        Fault {
            name: "safety-death",
            what: "SIGKILL safety (lockstep): the sim damps on its own",
            run: safety_death,
        },
        Fault {
            name: "imu-stale",
            what: "the CV7 stream stalls (emulators)",
            run: imu_stale,
        },
        Fault {
            name: "imu-spike",
            what: "a 2000 N, 50 ms shove on the torso (lockstep)",
            run: imu_spike,
        },
        Fault {
            name: "actuator-error-bit",
            what: "a BEAR reports fault bit 0x10 (emulators)",
            run: actuator_error_bit,
        },
        Fault {
            name: "actuator-error-bit-sim",
            what: "the sim reports error byte 0x10 (lockstep)",
            run: actuator_error_bit_sim,
        },
        Fault {
            name: "actuator-missing",
            what: "a BEAR goes silent while running (emulators)",
            run: actuator_missing,
        },
        Fault {
            name: "actuator-missing-bring-up",
            what: "a BEAR is missing at bring-up (emulators)",
            run: actuator_missing_bring_up,
        },
        Fault {
            name: "checksum-storm",
            what: "every reply on the lower chain has a bad checksum (emulators)",
            run: checksum_storm,
        },
        Fault {
            name: "serial-garbage",
            what: "garbage bytes before every lower-chain reply (emulators)",
            run: serial_garbage,
        },
        Fault {
            name: "self-collision",
            what: "the controller folds the left forearm into the torso (lockstep)",
            run: self_collision,
        },
        Fault {
            name: "velocity-spike",
            what: "a 1 rad step on neck_pan's q_des (lockstep)",
            run: velocity_spike,
        },
        Fault {
            name: "oscillation",
            what: "0.05 rad at 15 Hz on left_elbow_pitch's q_des (lockstep)",
            run: oscillation,
        },
        Fault {
            name: "bad-config-sim",
            what: "artemis-sim with a wrong-typed field",
            run: bad_config_sim,
        },
        Fault {
            name: "bad-config-safety",
            what: "artemis-safety with a wrong-typed field",
            run: bad_config_safety,
        },
        Fault {
            name: "bad-config-controller",
            what: "artemis-controller with a wrong-typed field",
            run: bad_config_controller,
        },
        Fault {
            name: "bad-config-hardware",
            what: "artemis-hardware with a wrong-typed field",
            run: bad_config_hardware,
        },
        Fault {
            name: "bad-config-imu",
            what: "artemis-imu with a wrong-typed field",
            run: bad_config_imu,
        },
        Fault {
            name: "bad-config-launch",
            what: "artemis up with a wrong-typed profile field",
            run: bad_config_launch,
        },
        Fault {
            name: "logger-sigkill",
            what: "SIGKILL the logger mid-run (lockstep)",
            run: logger_sigkill,
        },
    ]
}

const HALT: &str = "HALT_DAMPING, sim SafetyDamping";

/// The sim's lockstep wait per tick for controller and safety, ms (`--wait-ms`; 30 in
/// config/sim.toml): long enough that a loaded machine does not time a tick out, so only the
/// fault makes a peer late; shorter than safety's lockstep joint-state age limit (1000 ms),
/// which a tick waiting for a dead controller would otherwise trip. A dead peer costs it 3
/// times, once (`max_consecutive_misses`).
const WAIT: &[&str] = &["--wait-ms", "500"];

/// The lockstep set for `ticks` with the matrix's lockstep wait.
fn stack(name: &str, ticks: u64, controller: &[&str], sim: &[&str]) -> Stack {
    let mut args = WAIT.to_vec();
    args.extend_from_slice(sim);
    Stack::start_lockstep_with(name, ticks, controller, &args)
}

/// Where a lockstep row's latency counts from.
#[derive(Clone, Copy)]
enum From {
    /// The last valid command (halt latency, docs/SAFETY.md).
    LastValidCommand,
    /// `fault_at`: a process flag starts the fault on exactly that tick.
    Flag,
    /// The newest sim tick seen when the harness injected the fault.
    Injected,
}

/// `code name: message` of a trip.
fn reason(st: &SafetyStatus) -> String {
    format!("[{}] {}", st.check, st.reason())
}

/// The started lockstep stack `s` run to `end` with the fault injected at `fault_at` (`inject`, after which the
/// onset is the newest ground-truth tick); expects HALT_DAMPING by one of `rules` and the sim
/// damping from then on.
fn lockstep_trip(
    name: &'static str,
    mut s: Stack,
    fault_at: u64,
    end: u64,
    inject: impl FnOnce(&mut Stack),
    rules: &[u16],
    from: From,
) -> (Row, Record) {
    let mut rec = Record::default();
    let Some(at) = s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= fault_at) else {
        return (
            harness_error(name, HALT, &format!("no tick {fault_at}: {}", s.log("sim"))),
            rec,
        );
    };
    inject(&mut s);
    let onset = match from {
        From::Flag => fault_at,
        _ => at.header.seq,
    };
    if s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= end)
        .is_none()
    {
        return (
            harness_error(name, HALT, &format!("no tick {end}: {}", s.log("sim"))),
            rec,
        );
    }
    let row = match rec.first_trip() {
        None => Row {
            fault: name,
            expected: HALT.into(),
            observed: "OK (no trip)".into(),
            reason: "-".into(),
            latency: "-".into(),
            pass: false,
        },
        Some(trip) => {
            let damped = rec.applied_after(trip.trip_tick, AppliedMode::SafetyDamping);
            let observed = if damped {
                HALT.to_string()
            } else {
                format!(
                    "HALT_DAMPING, sim {:?}",
                    rec.truth.last().map(|t| t.applied_mode())
                )
            };
            let reference = match from {
                From::LastValidCommand => trip.last_valid_command_seq,
                From::Flag | From::Injected => onset,
            };
            Row {
                fault: name,
                expected: HALT.into(),
                observed,
                reason: reason(trip),
                latency: format!("{} ticks", trip.trip_tick as i64 - reference as i64),
                pass: damped && rules.contains(&trip.check) && trip.trip_tick >= onset,
            }
        }
    };
    (row, rec)
}

/// What a row observes when the harness could not get to the fault.
const HARNESS_ERROR: &str = "harness error";

fn harness_error(name: &'static str, expected: &str, why: &str) -> Row {
    let why: String = why.chars().take(2000).collect();
    Row {
        fault: name,
        expected: expected.into(),
        observed: HARNESS_ERROR.into(),
        reason: why,
        latency: "-".into(),
        pass: false,
    }
}

fn controller_sigkill(name: &'static str) -> Row {
    let kill = |s: &mut Stack| s.signal("controller", Signal::SIGKILL);
    lockstep_trip(
        name,
        stack(name, FAULT_AT + 1000, &[], &[]),
        FAULT_AT,
        FAULT_AT + 1000,
        kill,
        &[1, 2],
        From::LastValidCommand,
    )
    .0
}

fn controller_sigstop(name: &'static str) -> Row {
    // The stack's drop sends SIGCONT before SIGTERM.
    let stop = |s: &mut Stack| s.signal("controller", Signal::SIGSTOP);
    lockstep_trip(
        name,
        stack(name, FAULT_AT + 1000, &[], &[]),
        FAULT_AT,
        FAULT_AT + 1000,
        stop,
        &[1, 2],
        From::LastValidCommand,
    )
    .0
}

fn controller_nan(name: &'static str) -> Row {
    let at = FAULT_AT.to_string();
    let (mut row, rec) = lockstep_trip(
        name,
        stack(name, FAULT_AT + 1000, &["--fault-nan-after-tick", &at], &[]),
        FAULT_AT - 500,
        FAULT_AT + 1000,
        |_| {},
        &[3],
        From::LastValidCommand,
    );
    never_applied_non_finite(&mut row, &rec);
    row
}

fn controller_garbage(name: &'static str) -> Row {
    let at = FAULT_AT.to_string();
    let (mut row, rec) = lockstep_trip(
        name,
        stack(
            name,
            FAULT_AT + 1000,
            &["--fault-garbage-after-tick", &at],
            &[],
        ),
        FAULT_AT - 500,
        FAULT_AT + 1000,
        |_| {},
        // Any command check: non-finite, position, torque, gains, velocity, mode.
        &[3, 4, 5, 6, 7, 11],
        From::LastValidCommand,
    );
    never_applied_non_finite(&mut row, &rec);
    row
}

/// The sim's guard never applied a non-finite torque (the command was refused, not clamped).
fn never_applied_non_finite(row: &mut Row, rec: &Record) {
    if let Some(t) = rec
        .truth
        .iter()
        .find(|t| t.tau_applied.iter().any(|x| !x.is_finite()))
    {
        row.pass = false;
        row.observed = format!(
            "{}; non-finite torque applied at tick {}",
            row.observed, t.header.seq
        );
    }
}

fn layout_peer(name: &'static str) -> Row {
    let expected = "peer refused (exit 2), set OK";
    let mut s = stack(name, 1_000_000, &[], &[]);
    let mut rec = Record::default();
    if s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= FAULT_AT)
        .is_none()
    {
        return harness_error(name, expected, &s.log("sim"));
    }
    let t0 = Instant::now();
    let out = Command::new(binary("artemis-bus-probe"))
        .args(["--skew-layout", "sub", "joint_state"])
        .env("ARTEMIS_IOX_PREFIX", &s.prefix)
        .current_dir(repo_root())
        .output();
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let Ok(out) = out else {
        return harness_error(name, expected, "cannot run artemis-bus-probe");
    };
    let end = rec.truth.last().map_or(FAULT_AT, |t| t.header.seq) + 1000;
    if s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= end)
        .is_none()
    {
        return harness_error(name, expected, &s.log("sim"));
    }
    let err = String::from_utf8_lossy(&out.stderr);
    let line = err
        .lines()
        .find(|l| l.contains("differs"))
        .unwrap_or("")
        .trim();
    let named = line.contains("artemis/joint_state") && line.contains("layout");
    let trip = rec.first_trip().map(reason);
    let observed = format!(
        "peer {} (exit {:?}), set {}",
        if out.status.code() == Some(2) {
            "refused"
        } else {
            "not refused"
        },
        out.status.code(),
        if trip.is_none() {
            "OK".to_string()
        } else {
            format!("tripped {}", trip.clone().unwrap())
        }
    );
    Row {
        fault: name,
        expected: expected.into(),
        pass: observed == "peer refused (exit Some(2)), set OK" && named,
        observed: observed.replace("exit Some(2)", "exit 2"),
        reason: if line.is_empty() {
            err.trim().to_string()
        } else {
            line.to_string()
        },
        latency: format!("{ms:.0} ms"),
    }
}

fn layout_controller(name: &'static str) -> Row {
    let expected = "controller refuses (exit != 0)";
    let mut t = Stack::new(name);
    t.spawn(
        "skewed",
        "artemis-bus-probe",
        &["--skew-layout", "pub", "joint_command", "--count", "100000"],
    );
    std::thread::sleep(Duration::from_millis(500));
    let t0 = Instant::now();
    t.spawn("controller", "artemis-controller", &[]);
    let code = t.wait_exit("controller", Duration::from_secs(60));
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let log = t.log("controller");
    let line = log
        .lines()
        .find(|l| l.contains("differs"))
        .unwrap_or("")
        .trim()
        .to_string();
    let refused = code.is_some_and(|c| c != 0);
    Row {
        fault: name,
        expected: expected.into(),
        observed: match code {
            Some(c) if c != 0 => expected.to_string(),
            c => format!("controller ran on (exit {c:?})"),
        },
        pass: refused && line.contains("artemis/joint_command"),
        reason: line,
        latency: format!("{ms:.0} ms"),
    }
}

fn safety_death(name: &'static str) -> Row {
    let expected = "sim FallbackDamping";
    let end = FAULT_AT + 1000;
    let mut s = stack(name, end, &[], &[]);
    let mut rec = Record::default();
    let Some(at) = s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= FAULT_AT) else {
        return harness_error(name, expected, &s.log("sim"));
    };
    s.signal("safety", Signal::SIGKILL);
    if s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= end)
        .is_none()
    {
        return harness_error(name, expected, &s.log("sim"));
    }
    let onset = at.header.seq;
    let first = rec.first_applied(onset, AppliedMode::FallbackDamping);
    let held = first.is_some_and(|f| rec.applied_after(f, AppliedMode::FallbackDamping));
    let line = s
        .log("sim")
        .lines()
        .find(|l| l.to_lowercase().contains("safety") && l.to_lowercase().contains("stale"))
        .unwrap_or("safety heartbeat stale (config/sim.toml [defence])")
        .trim()
        .to_string();
    Row {
        fault: name,
        expected: expected.into(),
        observed: if held {
            expected.into()
        } else {
            format!("sim {:?}", rec.truth.last().map(|t| t.applied_mode()))
        },
        reason: line,
        // Ground truth of tick k reports the mode applied on k − 1.
        latency: first.map_or("-".into(), |f| format!("{} ticks", f - 1 - onset)),
        pass: held,
    }
}

fn imu_spike(name: &'static str) -> Row {
    // ~50 m/s² on a ~39 kg robot, over several 500 Hz IMU samples. The publisher exists
    // before the sim starts, so the sim is connected to it when the shove is sent.
    let mut s = Stack::new(name);
    let mut push = s.bus.publisher::<artemis_msgs::SimPush>().unwrap();
    s.spawn_lockstep_with(FAULT_AT + 1000, &[], WAIT);
    let (row, _) = lockstep_trip(
        name,
        s,
        FAULT_AT,
        FAULT_AT + 1000,
        move |_| {
            push.publish(&artemis_msgs::SimPush::new(
                "body",
                [2000.0, 0.0, 0.0],
                0.05,
            ))
            .unwrap();
        },
        &[104, 105],
        From::Injected,
    );
    row
}

fn actuator_error_bit_sim(name: &'static str) -> Row {
    let f = format!("left_knee_pitch:{FAULT_AT}:0x10");
    lockstep_trip(
        name,
        stack(name, FAULT_AT + 500, &[], &["--fault-error-byte", &f]),
        FAULT_AT,
        FAULT_AT + 500,
        |_| {},
        &[107],
        From::Flag,
    )
    .0
}

fn self_collision(name: &'static str) -> Row {
    let f = format!("left_elbow_pitch:{FAULT_AT}:-1.5");
    lockstep_trip(
        name,
        stack(name, FAULT_AT + 2500, &["--fault-posture", &f], &[]),
        FAULT_AT,
        FAULT_AT + 2500,
        |_| {},
        &[100],
        From::Flag,
    )
    .0
}

fn velocity_spike(name: &'static str) -> Row {
    let f = format!("neck_pan:{FAULT_AT}:1.0");
    lockstep_trip(
        name,
        stack(name, FAULT_AT + 1000, &["--fault-velocity-step", &f], &[]),
        FAULT_AT,
        FAULT_AT + 1000,
        |_| {},
        &[101],
        From::Flag,
    )
    .0
}

fn oscillation(name: &'static str) -> Row {
    let f = format!("left_elbow_pitch:{FAULT_AT}:0.05:15");
    lockstep_trip(
        name,
        stack(name, FAULT_AT + 1500, &["--fault-oscillation", &f], &[]),
        FAULT_AT,
        FAULT_AT + 1500,
        |_| {},
        &[106],
        From::Flag,
    )
    .0
}

fn logger_sigkill(name: &'static str) -> Row {
    let expected = "logger gone; OK, no trip, controller as before";
    let (start, kill_at, end) = (FAULT_AT, FAULT_AT + 2000, FAULT_AT + 5000);
    let mut s = stack(name, end, &[], &[]);
    let mut rec = Record::default();
    if s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= start)
        .is_none()
    {
        return harness_error(name, expected, &s.log("sim"));
    }
    let mcap = s.dir().join("run.mcap").display().to_string();
    s.spawn("logger", "artemis-logger", &["--output", &mcap]);
    if s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= kill_at)
        .is_none()
    {
        return harness_error(name, expected, &s.log("sim"));
    }
    let before = rec.controller.last().and_then(|c| c.state().ok());
    let logged = std::fs::metadata(&mcap).map_or(0, |m| m.len());
    s.signal("logger", Signal::SIGKILL);
    let killed = s.wait_exit("logger", Duration::from_secs(10)).is_none()
        && s.proc("logger").child.try_wait().ok().flatten().is_some();
    let from = rec.truth.last().map_or(kill_at, |t| t.header.seq);
    if s.run_until(TIMEOUT, &mut rec, |t| t.header.seq >= end)
        .is_none()
    {
        return harness_error(name, expected, &s.log("sim"));
    }
    let after: Vec<_> = rec.truth.iter().filter(|t| t.header.seq > from).collect();
    let min_z = after
        .iter()
        .map(|t| t.base_position[2])
        .fold(f64::INFINITY, f64::min);
    let commanded = !after.is_empty()
        && after
            .iter()
            .all(|t| t.applied_mode() == Ok(AppliedMode::Command));
    let states: Vec<_> = rec
        .controller
        .iter()
        .filter(|c| c.tick > from)
        .filter_map(|c| c.state().ok())
        .collect();
    let same = !states.is_empty() && states.iter().all(|st| Some(*st) == before);
    let trip = rec.first_trip().map(reason);
    let ok = killed && trip.is_none() && commanded && same && min_z > 0.8 && logged > 0;
    Row {
        fault: name,
        expected: expected.into(),
        observed: if ok {
            expected.into()
        } else {
            format!(
                "killed {killed}, trip {trip:?} at tick {:?} (killed at {from}), sim commanded {commanded}, states {:?}, logged {logged} B",
                rec.first_trip().map(|t| t.trip_tick),
                states.last()
            )
        },
        reason: format!(
            "controller {:?} for {} ticks after the kill, pelvis >= {min_z:.3} m",
            before.unwrap_or(FsmState::Passive),
            end - from
        ),
        latency: "-".into(),
        pass: ok,
    }
}

// ---- emulator rows -------------------------------------------------------------------------

const DAMPED: &str = "HALT_DAMPING, both chains damping";

/// The rig with the real controller standing the emulated robot (STAND, safety OK, torque
/// enabled on both chains), or why not.
fn standing_rig() -> Result<Rig, String> {
    let mut rig = Rig::start();
    rig.spawn_bench_controller();
    let mut ctl = rig
        .bus
        .subscriber::<artemis_msgs::ControllerStatus>()
        .unwrap();
    let mut safety = rig.bus.subscriber::<SafetyStatus>().unwrap();
    let (mut state, mut st) = (None, SafetyStatus::default());
    let t0 = Instant::now();
    while !(state == Some(FsmState::Stand)
        && st.state() == Ok(SafetyState::Ok)
        && torque_enable(&rig.lower, 4) == 1
        && torque_enable(&rig.upper, 1) == 1)
    {
        while let Ok(Some(c)) = ctl.receive() {
            state = c.state().ok();
        }
        while let Ok(Some(s)) = safety.receive() {
            st = s;
        }
        if t0.elapsed() > Duration::from_secs(60) {
            return Err(format!(
                "no STAND ({state:?}, safety {}):\n{}",
                st.reason(),
                rig.logs()
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(rig)
}

/// Stands the emulated robot, injects `inject` and waits (10 s at most) for safety to latch and
/// both chains to damp. Expects one of `rules`.
fn emulator_trip(name: &'static str, inject: impl FnOnce(&Rig), rules: &[u16]) -> Row {
    let rig = match standing_rig() {
        Ok(r) => r,
        Err(e) => return harness_error(name, DAMPED, &e),
    };
    let mut safety = rig.bus.subscriber::<SafetyStatus>().unwrap();
    let mut trip: Option<SafetyStatus> = None;
    // Standing under safety past STAND's ramp first (the bare emulated rotors ring a little
    // on it): the fault, not the bring-up, must trip.
    std::thread::sleep(Duration::from_millis(3000));
    while let Ok(Some(s)) = safety.receive() {
        if s.state() == Ok(SafetyState::HaltDamping) {
            return harness_error(
                name,
                DAMPED,
                &format!("tripped before the fault: {}", s.reason()),
            );
        }
    }
    inject(&rig);
    let t0 = Instant::now();
    let damped = loop {
        while let Ok(Some(s)) = safety.receive() {
            if trip.is_none() && s.state() == Ok(SafetyState::HaltDamping) {
                trip = Some(s);
            }
        }
        if trip.is_some() && torque_enable(&rig.lower, 4) == 3 && torque_enable(&rig.upper, 1) == 3
        {
            break Some(t0.elapsed());
        }
        if t0.elapsed() > Duration::from_secs(10) {
            break None;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let observed = match (&trip, damped) {
        (Some(_), Some(_)) => DAMPED.to_string(),
        (Some(_), None) => format!(
            "HALT_DAMPING, torque enable lower {} upper {}",
            torque_enable(&rig.lower, 4),
            torque_enable(&rig.upper, 1)
        ),
        (None, _) => "OK (no trip)".into(),
    };
    Row {
        fault: name,
        expected: DAMPED.into(),
        pass: damped.is_some() && trip.is_some_and(|t| rules.contains(&t.check)),
        observed,
        reason: trip.as_ref().map_or("-".into(), reason),
        latency: damped.map_or("-".into(), |d| format!("{:.0} ms", d.as_secs_f64() * 1e3)),
    }
}

fn imu_stale(name: &'static str) -> Row {
    emulator_trip(
        name,
        |r| {
            r.imu.set_faults(cv7_emulator::Faults {
                stall: true,
                ..Default::default()
            })
        },
        &[9],
    )
}

fn actuator_error_bit(name: &'static str) -> Row {
    // 0x10: joint limit exceeded, a fault bit (docs/PROTOCOLS.md 1.7), on left_knee_pitch.
    emulator_trip(
        name,
        |r| {
            r.lower.set_faults(bear_emulator::Faults {
                error_bits: vec![(4, 0x10)],
                ..Default::default()
            })
        },
        &[107],
    )
}

fn actuator_missing(name: &'static str) -> Row {
    emulator_trip(
        name,
        |r| {
            r.lower.set_faults(bear_emulator::Faults {
                missing: vec![3],
                ..Default::default()
            })
        },
        &[107],
    )
}

fn checksum_storm(name: &'static str) -> Row {
    emulator_trip(
        name,
        |r| {
            r.lower.set_faults(bear_emulator::Faults {
                corrupt_checksum: bear_emulator::Rule::always(&[]),
                ..Default::default()
            })
        },
        &[107],
    )
}

fn serial_garbage(name: &'static str) -> Row {
    let expected = "OK, STAND, torque enabled (frames resynchronised)";
    let rig = match standing_rig() {
        Ok(r) => r,
        Err(e) => return harness_error(name, expected, &e),
    };
    let mut safety = rig.bus.subscriber::<SafetyStatus>().unwrap();
    let before = rig.lower.stats();
    rig.lower.set_faults(bear_emulator::Faults {
        garbage: bear_emulator::Rule::always(&[]),
        ..Default::default()
    });
    let t0 = Instant::now();
    let mut trip = None;
    while t0.elapsed() < Duration::from_secs(3) {
        while let Ok(Some(s)) = safety.receive() {
            if trip.is_none() && s.state() == Ok(SafetyState::HaltDamping) {
                trip = Some(s);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let after = rig.lower.stats();
    let enabled = torque_enable(&rig.lower, 4) == 1 && torque_enable(&rig.upper, 1) == 1;
    let frames = after.frames - before.frames;
    let ok = trip.is_none() && enabled && frames > 1000;
    Row {
        fault: name,
        expected: expected.into(),
        observed: if ok {
            expected.into()
        } else {
            format!("trip {:?}, enabled {enabled}", trip.as_ref().map(reason))
        },
        reason: format!("{frames} frames with garbage in 3 s, no trip"),
        latency: "-".into(),
        pass: ok,
    }
}

fn actuator_missing_bring_up(name: &'static str) -> Row {
    let expected = "hardware refuses to start (exit 1)";
    let mut rig = Rig::start_with(|lower, _| {
        lower.set_faults(bear_emulator::Faults {
            missing: vec![3],
            ..Default::default()
        })
    });
    let t0 = Instant::now();
    let code = loop {
        if let Ok(Some(st)) = rig.procs.0[0].try_wait() {
            break st.code();
        }
        if t0.elapsed() > Duration::from_secs(30) {
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let log = std::fs::read_to_string(rig.dir.join("hw.log")).unwrap_or_default();
    let line = log
        .lines()
        .find(|l| l.contains("refused"))
        .unwrap_or("")
        .trim()
        .to_string();
    Row {
        fault: name,
        expected: expected.into(),
        observed: match code {
            Some(1) => expected.into(),
            c => format!("exit {c:?}"),
        },
        pass: code == Some(1) && line.contains("left_hip_pitch"),
        reason: line,
        latency: format!("{ms:.0} ms"),
    }
}

// ---- bad configuration ---------------------------------------------------------------------

const REFUSED: &str = "refuses to start (exit != 0), names file and field";

/// Runs `bin args` with `file` (a copy of `config` with `from` replaced by `to`) and expects
/// a non-zero exit naming the file and `field`.
fn bad_config(
    name: &'static str,
    bin: &str,
    config: &str,
    from: &str,
    to: &str,
    field: &str,
    args: impl Fn(&str) -> Vec<String>,
) -> Row {
    let dir = tempfile::Builder::new()
        .prefix("artemis-fault-config-")
        .tempdir()
        .expect("scratch dir");
    let text = std::fs::read_to_string(repo_root().join(config)).unwrap_or_default();
    if !text.contains(from) {
        return harness_error(name, REFUSED, &format!("{config} has no {from:?}"));
    }
    let file = dir.path().join(Path::new(config).file_name().unwrap());
    std::fs::write(&file, text.replacen(from, to, 1)).unwrap();
    let file_s = file.display().to_string();
    let t0 = Instant::now();
    let out = Command::new(binary(bin))
        .args(args(&file_s))
        .current_dir(repo_root())
        .env(
            "ARTEMIS_IOX_PREFIX",
            artemis_bus::BusConfig::unique_for_test(name).prefix,
        )
        .stdin(std::process::Stdio::null())
        .output();
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let Ok(out) = out else {
        return harness_error(name, REFUSED, &format!("cannot run {bin}"));
    };
    let err =
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout);
    // The message without TOML's source excerpt (`48 | …`, `|`, `^^^`).
    let line = err
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('|') && !l.starts_with('^'))
        .filter(|l| {
            l.split_once(" |")
                .is_none_or(|(n, _)| n.parse::<u32>().is_err())
        })
        .collect::<Vec<_>>()
        .join(" ");
    let named = err.contains(&file_s) && err.contains(field);
    let code = out.status.code();
    let refused = code.is_some_and(|c| c != 0);
    Row {
        fault: name,
        expected: REFUSED.into(),
        observed: match (refused, named) {
            (true, true) => REFUSED.into(),
            (true, false) => format!("exit {code:?}, message lacks the file or {field:?}"),
            (false, _) => format!("ran (exit {code:?})"),
        },
        pass: refused && named,
        reason: format!(
            "exit {}: {}",
            code.unwrap_or(-1),
            line.replace(
                &file_s,
                &format!("<tmp>/{}", file.file_name().unwrap().to_string_lossy())
            )
        ),
        latency: format!("{ms:.0} ms"),
    }
}

fn bad_config_sim(name: &'static str) -> Row {
    bad_config(
        name,
        "artemis-sim",
        "config/sim.toml",
        "wait_ms = ",
        "wait_ms = \"ten\" # ",
        "wait_ms",
        |f| {
            vec![
                "--config".into(),
                f.into(),
                "--lockstep".into(),
                "--max-ticks".into(),
                "1".into(),
            ]
        },
    )
}

fn bad_config_safety(name: &'static str) -> Row {
    bad_config(
        name,
        "artemis-safety",
        "config/safety.toml",
        "velocity_max = ",
        "velocity_max = \"fast\" # ",
        "velocity_max",
        |f| vec!["--config".into(), f.into(), "--lockstep".into()],
    )
}

fn bad_config_controller(name: &'static str) -> Row {
    bad_config(
        name,
        "artemis-controller",
        "config/controller.toml",
        "settle_time = ",
        "settle_time = \"soon\" # ",
        "settle_time",
        |f| vec!["--config".into(), f.into(), "--lockstep".into()],
    )
}

fn bad_config_hardware(name: &'static str) -> Row {
    bad_config(
        name,
        "artemis-hardware",
        "config/hw.toml",
        "max_missed_cycles = ",
        "max_missed_cycles = \"many\" # ",
        "max_missed_cycles",
        |f| vec!["--config".into(), f.into()],
    )
}

fn bad_config_imu(name: &'static str) -> Row {
    bad_config(
        name,
        "artemis-imu",
        "config/hw.toml",
        "stale_ms = ",
        "stale_ms = \"late\" # ",
        "stale_ms",
        |f| vec!["--config".into(), f.into()],
    )
}

fn bad_config_launch(name: &'static str) -> Row {
    bad_config(
        name,
        "artemis",
        "config/launch/sim.toml",
        "stop_timeout_ms = ",
        "stop_timeout_ms = \"soon\" # ",
        "stop_timeout_ms",
        |f| {
            let run =
                std::env::temp_dir().join(format!("artemis-fault-launch-{}", std::process::id()));
            vec![
                "--run-dir".into(),
                run.display().to_string(),
                "up".into(),
                "--profile".into(),
                f.into(),
                "--quiet".into(),
            ]
        },
    )
}

/// Runs `faults` in order (each isolated: a panicking row is a failed row), printing progress on
/// stderr.
pub fn run(faults: &[Fault]) -> Vec<Row> {
    let mut rows = vec![];
    for f in faults {
        eprintln!("fault-matrix: {} ({}) ...", f.name, f.what);
        let t0 = Instant::now();
        let run = f.run;
        let name = f.name;
        let once = move || {
            std::panic::catch_unwind(move || run(name)).unwrap_or_else(|p| {
                let why = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                harness_error(name, "-", &format!("panicked: {why}"))
            })
        };
        // A harness error (the set never got to the fault: e.g. a real-time emulator row
        // tripped on a loaded machine before it) is not the fault's outcome: try again, twice.
        let mut row = once();
        let mut attempt = 1;
        while row.observed == HARNESS_ERROR && attempt < 3 {
            eprintln!(
                "fault-matrix: {name}: harness error ({}), again",
                row.reason
            );
            attempt += 1;
            row = once();
        }
        if attempt > 1 {
            row.reason = format!("{} (attempt {attempt}: harness errors before)", row.reason);
        }
        eprintln!(
            "fault-matrix: {} {} in {:.0} s: {}",
            f.name,
            if row.pass { "PASS" } else { "FAIL" },
            t0.elapsed().as_secs_f64(),
            row.observed
        );
        rows.push(row);
    }
    rows
}

/// The rows as a Markdown table (what docs/RELIABILITY.md holds).
pub fn table(rows: &[Row]) -> String {
    let cell = |s: &str| s.replace('|', "\\|").replace('\n', " ");
    let mut out = String::from(
        "| fault | expected safe state | observed | reason | latency | |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.fault,
            cell(&r.expected),
            cell(&r.observed),
            cell(&r.reason),
            r.latency,
            if r.pass { "pass" } else { "**FAIL**" }
        );
    }
    out
}
