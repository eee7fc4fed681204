//! `artemis-hardware` as a real process against two BEAR emulators on pseudo-terminals.

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::{CommandMode, JointCommand, JointState, SafetyState, SafetyStatus};
use bear_emulator::{ChainModel, Device, Emulator, Faults, Kind, spawn};

const EXE: &str = env!("CARGO_BIN_EXE_artemis-hardware");
const REPO_CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/hw.toml");

struct Rig {
    lower: Emulator,
    upper: Emulator,
    /// Removed when the rig drops.
    config: tempfile::TempPath,
    prefix: BusConfig,
    /// One rig at a time: each runs a 1 kHz process and two emulated chains on wall time, and
    /// five at once on two loaded cores starved them (an actuator of the healthy chain missed
    /// its replies too, in one `.ci/run`).
    _one_at_a_time: std::sync::MutexGuard<'static, ()>,
}

static ONE_RIG: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn rig(tag: &str) -> Rig {
    let one = ONE_RIG.lock().unwrap_or_else(|e| e.into_inner());
    let mut l: Vec<Device> = (1..=10).map(|i| Device::new(i, Kind::Actuator)).collect();
    for id in [11, 12] {
        let mut d = Device::new(id, Kind::ContactSensor);
        d.contact = (200.0, 150.0);
        l.push(d);
    }
    let lower = spawn(ChainModel::new(l, 1)).unwrap();
    let upper = spawn(ChainModel::new(
        (1..=10).map(|i| Device::new(i, Kind::Actuator)).collect(),
        2,
    ))
    .unwrap();
    // Repository layout with the emulators' ports and pty-sized margins.
    let text = std::fs::read_to_string(REPO_CONFIG)
        .unwrap()
        .replace("/dev/artemis-lower", &lower.path)
        .replace("/dev/artemis-upper", &upper.path)
        .replace("margin_us = 2000", "margin_us = 20000")
        .replace("bulk_margin_us = 400", "bulk_margin_us = 3000")
        .replace("max_missed_cycles = 10", "max_missed_cycles = 200")
        // Do not put SCHED_FIFO threads on a shared 2-core test machine.
        .replace("lock_memory = true", "lock_memory = false")
        .replace("priority = 80", "priority = 0");
    let config = tempfile::Builder::new()
        .prefix(&format!("artemis-hw-{tag}-"))
        .suffix(".toml")
        .tempfile()
        .unwrap()
        .into_temp_path();
    std::fs::write(&config, text).unwrap();
    Rig {
        lower,
        upper,
        config,
        prefix: BusConfig::unique_for_test(tag),
        _one_at_a_time: one,
    }
}

fn start(r: &Rig) -> Child {
    Command::new(EXE)
        .arg("--config")
        .arg(&r.config)
        .args(["--bus-prefix", &r.prefix.prefix])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_exit(c: &mut Child, within: Duration) -> (i32, String) {
    let t0 = Instant::now();
    loop {
        if let Some(st) = c.try_wait().unwrap() {
            let mut err = String::new();
            c.stderr.take().unwrap().read_to_string(&mut err).unwrap();
            return (st.code().unwrap_or(-1), err);
        }
        if t0.elapsed() > within {
            let _ = c.kill();
            let _ = c.wait();
            panic!("process did not exit within {within:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn stop(mut c: Child) {
    let _ = nix_kill(&c);
    let _ = wait_exit(&mut c, Duration::from_secs(5));
}

fn nix_kill(c: &Child) -> std::io::Result<()> {
    // SIGTERM so the process damps and exits cleanly.
    Command::new("kill")
        .args(["-TERM", &c.id().to_string()])
        .status()
        .map(|_| ())
}

fn torque_enable(e: &Emulator, id: u8) -> u32 {
    e.model().device(id).unwrap().torque_enable()
}

fn wait_for(what: &str, within: Duration, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < within, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn runs_publishes_commands_and_damps_on_stale_inputs() {
    let r = rig("run");
    let child = start(&r);
    let bus = Bus::open("hw_test", &r.prefix).unwrap();
    let mut sub = bus.subscriber::<JointState>().unwrap();
    let mut pub_cmd = bus.publisher::<JointCommand>().unwrap();
    let mut pub_safe = bus.publisher::<SafetyStatus>().unwrap();
    let mut last = JointState::default();
    wait_for("JointState", Duration::from_secs(20), || {
        if let Ok(Some(s)) = sub.latest() {
            last = s;
        }
        last.header.seq > 50
    });
    assert_eq!(last.toe_force, [200.0, 200.0]);
    assert_eq!(last.heel_force, [150.0, 150.0]);
    assert!(last.error.iter().all(|e| *e == 0), "{:?}", last.error);
    // No commands and no safety: everything damps on the process's own authority.
    assert_eq!(torque_enable(&r.lower, 1), 3);
    assert_eq!(torque_enable(&r.upper, 10), 3);

    // Fresh commands and an OK heartbeat: actuators are enabled and track q_des.
    let mut cmd = JointCommand::default();
    cmd.set_mode(CommandMode::Command);
    cmd.q_des[0] = 0.2;
    cmd.q_des[19] = -0.3;
    cmd.kp = [200.0; 20];
    cmd.kd = [4.0; 20];
    let mut safe = SafetyStatus::default();
    safe.set_state(SafetyState::Ok);
    // Until both chains are enabled and the two joints are at their targets (emulator physics
    // runs on wall time, so a loaded machine needs longer).
    let tracking = |last: &JointState| {
        torque_enable(&r.lower, 1) == 1
            && torque_enable(&r.upper, 10) == 1
            && (last.q[0] - 0.2).abs() < 0.03
            && (last.q[19] + 0.3).abs() < 0.03
    };
    let t0 = Instant::now();
    while !tracking(&last) && t0.elapsed() < Duration::from_secs(30) {
        if let Ok(Some(s)) = sub.latest() {
            last = s;
        }
        cmd.source_seq = last.header.seq;
        safe.tick = last.header.seq;
        pub_cmd.publish(&cmd).unwrap();
        pub_safe.publish(&safe).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    eprintln!("tracking after {:?}", t0.elapsed());
    assert_eq!(torque_enable(&r.lower, 1), 1);
    assert_eq!(torque_enable(&r.upper, 10), 1);
    assert!(
        (last.q[0] - 0.2).abs() < 0.03,
        "left_hip_yaw at {}",
        last.q[0]
    );
    assert!(
        (last.q[19] + 0.3).abs() < 0.03,
        "neck_tilt at {}",
        last.q[19]
    );

    // Commands and heartbeat stop: both chains damp. The 20-tick limit is checked in ticks
    // (artemis-guard's tests, tests/tests/halt.rs); only the outcome is checked here.
    let t0 = Instant::now();
    wait_for("fallback damping", Duration::from_secs(30), || {
        torque_enable(&r.lower, 1) == 3 && torque_enable(&r.upper, 10) == 3
    });
    eprintln!("damped {:?} after the inputs stopped", t0.elapsed());

    // A second hardware process on the same ports is refused.
    let mut second = start(&r);
    let (code, err) = wait_exit(&mut second, Duration::from_secs(10));
    assert_eq!(code, 1);
    assert!(
        err.contains("chain lower") && err.contains("already in use"),
        "{err}"
    );
    stop(child);
}

#[test]
fn missing_actuator_refuses_to_start_naming_it() {
    let r = rig("missing");
    r.upper.set_faults(Faults {
        missing: vec![9],
        ..Faults::default()
    });
    let mut c = start(&r);
    let (code, err) = wait_exit(&mut c, Duration::from_secs(20));
    assert_eq!(code, 1);
    assert!(
        err.contains("bring-up of chain upper refused: actuator ID 9 (neck_pan) missing"),
        "{err}"
    );
}

#[test]
fn silent_actuator_while_running_damps_everything_and_is_reported() {
    let r = rig("lost");
    let child = start(&r);
    let bus = Bus::open("hw_test_lost", &r.prefix).unwrap();
    let mut sub = bus.subscriber::<JointState>().unwrap();
    let mut pub_cmd = bus.publisher::<JointCommand>().unwrap();
    let mut pub_safe = bus.publisher::<SafetyStatus>().unwrap();
    let mut cmd = JointCommand::default();
    cmd.set_mode(CommandMode::Command);
    cmd.kp = [100.0; 20];
    let mut safe = SafetyStatus::default();
    safe.set_state(SafetyState::Ok);
    let mut last = JointState::default();
    // Feeds fresh commands and heartbeats until `done` holds for the newest joint state (fails
    // after a generous 30 s: the emulated chains run on wall time).
    let mut feed = |what: &str, last: &mut JointState, done: &dyn Fn(&JointState) -> bool| {
        let t0 = Instant::now();
        while !done(last) {
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "timed out waiting for {what}"
            );
            if let Ok(Some(s)) = sub.latest() {
                *last = s;
            }
            cmd.source_seq = last.header.seq;
            safe.tick = last.header.seq;
            pub_cmd.publish(&cmd).unwrap();
            pub_safe.publish(&safe).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    feed("enabled", &mut last, &|l| {
        l.header.seq >= 10 && torque_enable(&r.lower, 4) == 1
    });
    // Actuator 3 (left_hip_pitch) goes silent: after max_missed_cycles (200 in this rig) the
    // process damps every joint although commands and heartbeat stay fresh.
    r.lower.set_faults(Faults {
        missing: vec![3],
        ..Faults::default()
    });
    feed("damping on the silent actuator", &mut last, &|l| {
        l.error[2] & artemis_hw::NO_REPLY != 0
            && torque_enable(&r.lower, 4) == 3
            && torque_enable(&r.upper, 1) == 3
    });
    // Timed from the damping seen, not from the fault: on a loaded machine the loop runs slower
    // than 1 kHz and the 200 missed cycles take longer, so a fixed window from the fault could
    // close before any once-a-second report counted a lost tick.
    let lost_at = Instant::now();
    assert_eq!(last.error[2] & artemis_hw::NO_REPLY, artemis_hw::NO_REPLY);
    assert_eq!(last.error[3], 0);
    assert_eq!(torque_enable(&r.lower, 4), 3);
    assert_eq!(torque_enable(&r.upper, 1), 3);
    // It answers again, but its own watchdog (50 in hw.toml) tripped while the host was silent
    // to it: it reports bit 3, and the process stays damped on the actuator fault.
    r.lower.set_faults(Faults::default());
    feed("its reply again", &mut last, &|l| {
        l.error[2] & artemis_hw::NO_REPLY == 0
    });
    assert_eq!(
        last.error[2],
        bear::ErrorByte::WATCHDOG_ESTOP,
        "{:?}",
        last.error
    );
    assert_eq!(torque_enable(&r.lower, 4), 3);
    assert_eq!(torque_enable(&r.upper, 1), 3);
    // The process reports its fallback counters once a second: run on until one falls after
    // the loss.
    feed("a counter report after the loss", &mut last, &|_| {
        lost_at.elapsed() > Duration::from_millis(1500)
    });
    assert_eq!(torque_enable(&r.lower, 4), 3, "damping must hold");
    let _ = nix_kill(&child);
    let mut child = child;
    let (_, err) = wait_exit(&mut child, Duration::from_secs(5));
    let lost: Vec<u64> = err
        .lines()
        .filter_map(|l| l.split(" lost ").nth(1))
        .filter_map(|t| t.split_whitespace().next()?.parse().ok())
        .collect();
    assert!(
        lost.iter().any(|n| *n > 0),
        "no ActuatorLost ticks reported:\n{err}"
    );
    assert!(err.contains("damping all actuators"), "{err}");
}

#[test]
fn restart_after_a_watchdog_trip_clears_it_at_bring_up() {
    let r = rig("restart");
    // A previous run left actuator 5 tripped.
    r.lower.model().device_mut(5).unwrap().fault_bits = bear::ErrorByte::WATCHDOG_ESTOP;
    let child = start(&r);
    let bus = Bus::open("hw_test_restart", &r.prefix).unwrap();
    let mut sub = bus.subscriber::<JointState>().unwrap();
    let mut last = JointState::default();
    wait_for("JointState", Duration::from_secs(20), || {
        if let Ok(Some(s)) = sub.latest() {
            last = s;
        }
        last.header.seq > 20
    });
    assert_eq!(last.error[4], 0);
    stop(child);
    // A physical E-stop (injected bit 3 that torque_enable = 0 does not clear) is refused.
    r.lower.set_faults(Faults {
        error_bits: vec![(5, 0x08)],
        ..Faults::default()
    });
    let mut c = start(&r);
    let (code, err) = wait_exit(&mut c, Duration::from_secs(20));
    assert_eq!(code, 1);
    assert!(
        err.contains("actuator ID 5 (left_ankle_pitch) reports a fault: watchdog/e-stop fault"),
        "{err}"
    );
}

/// Fresh commands and an OK heartbeat for the hardware process, published on every call.
struct Operator {
    sub: artemis_bus::Subscriber<JointState>,
    cmd_pub: artemis_bus::Publisher<JointCommand>,
    safe_pub: artemis_bus::Publisher<SafetyStatus>,
    cmd: JointCommand,
    safe: SafetyStatus,
    seq: u64,
}

impl Operator {
    fn new(bus: &Bus) -> Operator {
        let mut cmd = JointCommand::default();
        cmd.set_mode(CommandMode::Command);
        cmd.kp = [50.0; 20];
        cmd.kd = [2.0; 20];
        let mut safe = SafetyStatus::default();
        safe.set_state(SafetyState::Ok);
        Operator {
            sub: bus.subscriber::<JointState>().unwrap(),
            cmd_pub: bus.publisher::<JointCommand>().unwrap(),
            safe_pub: bus.publisher::<SafetyStatus>().unwrap(),
            cmd,
            safe,
            seq: 0,
        }
    }

    fn publish(&mut self) {
        if let Ok(Some(s)) = self.sub.latest() {
            self.seq = s.header.seq;
        }
        self.cmd.source_seq = self.seq;
        self.safe.tick = self.seq;
        self.cmd_pub.publish(&self.cmd).unwrap();
        self.safe_pub.publish(&self.safe).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn losing_one_chain_damps_the_other_while_commands_stay_fresh() {
    for lost in ["upper", "lower"] {
        let mut r = rig(&format!("chainloss-{lost}"));
        let child = start(&r);
        let bus = Bus::open("hw_test", &r.prefix).unwrap();
        let mut op = Operator::new(&bus);
        wait_for("both chains enabled", Duration::from_secs(20), || {
            op.publish();
            (1..=10).all(|id| torque_enable(&r.lower, id) == 1)
                && (1..=10).all(|id| torque_enable(&r.upper, id) == 1)
        });
        // The lost chain's adapter goes away mid-run (its emulator stops answering and closes
        // its pty). Commands and heartbeat stay fresh, so only the loss can damp the survivor.
        let survivor = if lost == "upper" {
            r.upper.stop();
            &r.lower
        } else {
            r.lower.stop();
            &r.upper
        };
        wait_for(
            "the surviving chain in damping",
            Duration::from_secs(5),
            || {
                op.publish();
                (1..=10).all(|id| torque_enable(survivor, id) == 3)
            },
        );
        stop(child);
    }
}
