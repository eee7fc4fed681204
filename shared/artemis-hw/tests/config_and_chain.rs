//! hw.toml validation, and a chain runner against the BEAR emulator over a pty.

use std::time::{Duration, Instant};

use artemis_hw::{ChainId, ChainRunner, HwConfig, NO_REPLY};
use artemis_msgs::{CommandMode, JOINT_NAMES, JointCommand, JointState};
use bear::{Bus, BusConfig, SerialTransport};
use bear_emulator::{ChainModel, Device, Faults, Kind, spawn};

const REPO_CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/hw.toml");

fn repo_text() -> String {
    std::fs::read_to_string(REPO_CONFIG).unwrap()
}

#[test]
fn repository_config_is_valid_and_complete() {
    let c = HwConfig::load(REPO_CONFIG).unwrap();
    assert_eq!(c.joints.len(), 20);
    for (i, j) in c.joints.iter().enumerate() {
        assert_eq!(j.index, i);
    }
    assert_eq!(c.chain_joints(ChainId::Lower).count(), 10);
    assert_eq!(c.chain_joints(ChainId::Upper).count(), 10);
    assert_eq!(c.joints[4].map.gear_ratio, 50.28099);
    assert_eq!(c.joints[18].map.gear_ratio, 9.0);
    assert_eq!(c.contact_sensors.len(), 2);
    assert_eq!(c.imu.as_ref().unwrap().rate_hz, 500);
}

#[test]
fn actuator_defaults_must_be_finite_and_in_range() {
    // Found by artemis-fuzz (hw-toml): `device_kd = nan` was accepted and would have been
    // programmed into every actuator at bring-up.
    let t = repo_text();
    for (from, to, field) in [
        ("device_kd = 0.0", "device_kd = nan", "actuator.device_kd"),
        ("device_kp = 0.0", "device_kp = -1.0", "actuator.device_kp"),
        ("device_kp = 0.0", "device_kp = inf", "actuator.device_kp"),
    ] {
        assert!(t.contains(from), "{from}");
        let e = HwConfig::parse(&t.replacen(from, to, 1), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains(field), "{to}: {e}");
    }
    let tc = t
        .lines()
        .find(|l| l.starts_with("torque_constant"))
        .unwrap();
    let e = HwConfig::parse(&t.replacen(tc, "torque_constant = nan", 1), "x.toml").unwrap_err();
    assert!(e.to_string().contains("actuator.torque_constant"), "{e}");
}

#[test]
fn config_errors_name_the_field() {
    let t = repo_text();
    let e = HwConfig::parse(
        &t.replacen("name = \"neck_tilt\"", "name = \"neck_tlit\"", 1),
        "x.toml",
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("joint[19] (neck_tlit).name: unknown joint"),
        "{e}"
    );
    let e = HwConfig::parse(
        &t.replacen(
            "name = \"neck_tilt\"\nchain = \"upper\"\nid = 10",
            "name = \"neck_tilt\"\nchain = \"upper\"\nid = 9",
            1,
        ),
        "x.toml",
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("ID 9 already used by neck_pan on chain upper"),
        "{e}"
    );
    let e =
        HwConfig::parse(&t.replacen("direction = -1", "direction = 2", 1), "x.toml").unwrap_err();
    assert!(
        e.to_string().contains(
            "joint[5] (right_hip_yaw).mapping: actuator map invalid: direction must be +1 or -1"
        ),
        "{e}"
    );
    let cut = t.find("[[joint]]\nname = \"neck_tilt\"").unwrap();
    let e = HwConfig::parse(&t[..cut], "x.toml").unwrap_err();
    assert!(e.to_string().contains("missing joints: neck_tilt"), "{e}");
    let e = HwConfig::parse(
        &t.replacen("bulk_retries = 0", "bulk_retries = 0\nbogus = 1", 1),
        "x.toml",
    )
    .unwrap_err();
    assert!(e.to_string().contains("bogus"), "{e}");
    let e = HwConfig::parse(
        &t.replacen("foot = \"right\"", "foot = \"middle\"", 1),
        "x.toml",
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("contact_sensor[1].foot: 'middle' is not left or right"),
        "{e}"
    );
}

fn lower_emulator() -> bear_emulator::Emulator {
    let mut devs: Vec<Device> = (1..=10).map(|i| Device::new(i, Kind::Actuator)).collect();
    for id in [11, 12] {
        let mut d = Device::new(id, Kind::ContactSensor);
        d.contact = (100.0 + id as f32, 50.0 + id as f32);
        devs.push(d);
    }
    spawn(ChainModel::new(devs, 5)).unwrap()
}

fn runner(emu: &bear_emulator::Emulator) -> ChainRunner<SerialTransport> {
    let cfg = HwConfig::load(REPO_CONFIG).unwrap();
    let bus_cfg = BusConfig {
        margin_us: 20_000,
        bulk_margin_us: 20_000,
        ..cfg.bus
    };
    let bus = Bus::new(
        SerialTransport::open(&emu.path, bus_cfg.baud).unwrap(),
        bus_cfg,
    );
    ChainRunner::new(ChainId::Lower, bus, &cfg).unwrap()
}

#[test]
#[allow(clippy::needless_range_loop)] // joint index drives three arrays
fn lower_chain_brings_up_and_tracks_commands() {
    let emu = lower_emulator();
    let mut r = runner(&emu);
    let found = r.bring_up().unwrap();
    assert_eq!(found.len(), 10);
    // Bring-up leaves actuators in mode 3 and damping.
    for id in 1..=10u8 {
        let m = emu.model();
        let d = m.device(id).unwrap();
        assert_eq!(d.cfg(bear::ConfigReg::Mode), bear::RegValue::U32(3));
        assert_eq!(d.torque_enable(), 3);
    }
    let mut cmd = JointCommand::default();
    cmd.set_mode(CommandMode::Command);
    for i in 0..10 {
        cmd.q_des[i] = 0.1 * (i as f64 + 1.0) * if i % 2 == 0 { 1.0 } else { -1.0 };
        cmd.kp[i] = 300.0;
        cmd.kd[i] = 5.0;
    }
    let mut st = JointState::default();
    // Cycle until every joint has settled (about 0.8 s unloaded; up to 10 s on a loaded machine,
    // where fewer cycles run per second), then check all of them.
    let t0 = Instant::now();
    let settled = |st: &JointState| (0..10).all(|i| (st.q[i] - cmd.q_des[i]).abs() < 0.02);
    while t0.elapsed() < Duration::from_millis(800)
        || (!settled(&st) && t0.elapsed() < Duration::from_secs(10))
    {
        r.cycle(CommandMode::Command, &cmd, &mut st).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    for i in 0..10 {
        assert!(
            (st.q[i] - cmd.q_des[i]).abs() < 0.02,
            "{} at {} wants {}",
            JOINT_NAMES[i],
            st.q[i],
            cmd.q_des[i]
        );
        assert_eq!(st.error[i], 0);
    }
    // The right leg has direction -1: its rotors turn the other way.
    let rotor9 = emu.model().device(9).unwrap().position;
    assert!(rotor9 * st.q[8] < 0.0, "rotor {rotor9}, joint {}", st.q[8]);
    assert_eq!(st.toe_force, [111.0, 112.0]);
    assert_eq!(st.heel_force, [61.0, 62.0]);
    // Damping mode reaches the actuators through the bulk cycle.
    r.cycle(CommandMode::Damping, &cmd, &mut st).unwrap();
    std::thread::sleep(Duration::from_millis(5));
    assert_eq!(emu.model().device(1).unwrap().torque_enable(), 3);
}

#[test]
fn missing_actuator_refuses_bring_up_and_is_flagged_per_cycle() {
    let emu = lower_emulator();
    emu.set_faults(Faults {
        missing: vec![7],
        ..Faults::default()
    });
    let mut r = runner(&emu);
    let e = r.bring_up().unwrap_err().to_string();
    assert!(e.contains("actuator ID 7 (right_hip_roll) missing"), "{e}");
    let mut st = JointState::default();
    let rep = r
        .cycle(CommandMode::Damping, &JointCommand::default(), &mut st)
        .unwrap();
    assert_eq!((rep.ok, rep.failed, rep.worst_missed), (11, 1, 1));
    assert_eq!(st.error[6], NO_REPLY);
    assert_eq!(st.error[5], 0);
}
