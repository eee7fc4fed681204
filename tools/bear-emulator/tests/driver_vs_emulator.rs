//! The real `bear` driver against the emulator over a pseudo-terminal, one test per fault.

use std::time::{Duration, Instant};

use bear::bringup::{Expected, check_chain};
use bear::{
    BulkCycle, Bus, BusConfig, ConfigReg, DeviceReply, ErrorByte, LastSeen, Mode, RegValue,
    ReplyFault, SerialTransport, StatusReg, TorqueEnable,
};
use bear_emulator::{ChainModel, Device, Emulator, Faults, Kind, Rule, spawn};

// The pty plus a loaded 2-core VM need a larger margin than a real FTDI link.
fn cfg() -> BusConfig {
    BusConfig {
        margin_us: 20_000,
        bulk_margin_us: 20_000,
        retries: 2,
        bulk_retries: 0,
        ..BusConfig::default()
    }
}

fn emulator(ids: &[u8]) -> Emulator {
    let devs = ids
        .iter()
        .map(|&i| Device::new(i, Kind::Actuator))
        .collect();
    spawn(ChainModel::new(devs, 7)).expect("pty")
}

fn bus(emu: &Emulator) -> Bus<SerialTransport> {
    Bus::new(
        SerialTransport::open(&emu.path, 8_000_000).expect("open pty"),
        cfg(),
    )
}

const READ: [StatusReg; 3] = [
    StatusReg::PresentPosition,
    StatusReg::PresentVelocity,
    StatusReg::PresentIq,
];
const WRITE: [StatusReg; 3] = [
    StatusReg::GoalPosition,
    StatusReg::GoalVelocity,
    StatusReg::GoalIq,
];

#[test]
fn ping_read_write_round_trip() {
    let emu = emulator(&[1, 2]);
    let mut b = bus(&emu);
    let p = b.ping(1).unwrap();
    assert!(p.error.is_ok());
    assert_eq!(p.version, 0x0001_0203);
    b.write_config(
        1,
        &[
            (ConfigReg::Mode, RegValue::U32(3)),
            (ConfigReg::PGainForce, RegValue::F32(2.5)),
        ],
    )
    .unwrap();
    let mut v = [RegValue::U32(0); 2];
    b.read_config(1, &[ConfigReg::Mode, ConfigReg::PGainForce], &mut v)
        .unwrap();
    assert_eq!(v, [RegValue::U32(3), RegValue::F32(2.5)]);
    // Config is refused while torque is enabled.
    b.set_torque_enable(1, TorqueEnable::Enabled).unwrap();
    b.write_config(1, &[(ConfigReg::Mode, RegValue::U32(0))])
        .unwrap();
    b.read_config(1, &[ConfigReg::Mode], &mut v[..1]).unwrap();
    assert_eq!(v[0], RegValue::U32(3));
    let mut te = [RegValue::U32(9)];
    b.read_status(1, &[StatusReg::TorqueEnable], &mut te)
        .unwrap();
    assert_eq!(te[0], RegValue::U32(1));
    assert_eq!(b.stats().failures, 0);
}

#[test]
fn joints_follow_impedance_commands() {
    let emu = emulator(&[1, 2]);
    let mut b = bus(&emu);
    for id in [1, 2] {
        b.write_config(
            id,
            &[
                (ConfigReg::Mode, RegValue::U32(Mode::DirectForce as u32)),
                (ConfigReg::PGainForce, RegValue::F32(2.0)),
                (ConfigReg::DGainForce, RegValue::F32(0.05)),
            ],
        )
        .unwrap();
        b.set_torque_enable(id, TorqueEnable::Enabled).unwrap();
    }
    let mut c = BulkCycle::new(&[1, 2], &READ, &WRITE).unwrap();
    c.set_write_f32(0, &[1.0, 0.0, 0.0]);
    c.set_write_f32(1, &[-2.0, 0.0, 0.0]);
    let t0 = Instant::now();
    let (mut cycles, mut complete) = (0, 0);
    // Until both joints are at their goals on a complete cycle. A cycle that misses its
    // deadline on a loaded machine is reported per device, so the share of complete cycles is
    // printed, not asserted (the driver benches measure it).
    let at_goal = |c: &BulkCycle| {
        c.all_ok()
            && (c.read_value(0, 0).unwrap().as_f32() - 1.0).abs() < 0.05
            && (c.read_value(1, 0).unwrap().as_f32() + 2.0).abs() < 0.05
    };
    while !at_goal(&c) {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "joints not at their goals after {cycles} cycles ({complete} complete)"
        );
        cycles += 1;
        if b.bulk(&mut c).unwrap() == 2 {
            complete += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    eprintln!("{complete}/{cycles} complete cycles in {:?}", t0.elapsed());
    let p1 = c.read_value(0, 0).unwrap().as_f32();
    let p2 = c.read_value(1, 0).unwrap().as_f32();
    assert!((p1 - 1.0).abs() < 0.05, "actuator 1 at {p1}, goal 1.0");
    assert!((p2 + 2.0).abs() < 0.05, "actuator 2 at {p2}, goal -2.0");
    // Damping (torque_enable = 3) brings a moving rotor to rest.
    b.set_torque_enable(1, TorqueEnable::Damping).unwrap();
    {
        let mut m = emu.model();
        m.device_mut(1).unwrap().velocity = 20.0;
    }
    let t0 = Instant::now();
    let mut v = [RegValue::F32(20.0)];
    while v[0].as_f32().abs() >= 0.5 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "still moving at {}",
            v[0].as_f32()
        );
        std::thread::sleep(Duration::from_millis(5));
        b.read_status(1, &[StatusReg::PresentVelocity], &mut v)
            .unwrap();
    }
    eprintln!("at rest after {:?}", t0.elapsed());
}

#[test]
fn dropped_replies_bounded_retries_then_clear_error() {
    let emu = emulator(&[1, 2]);
    emu.set_faults(Faults {
        drop_reply: Rule::always(&[2]),
        ..Faults::default()
    });
    let mut b = bus(&emu);
    let t0 = Instant::now();
    let e = b.ping(2).unwrap_err();
    let took = t0.elapsed();
    assert!(
        matches!(
            e,
            bear::BearError::NoReply {
                id: 2,
                attempts: 3,
                last: LastSeen::Silence,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("actuator 2 did not reply to ping after 3 attempts"),
        "{e}"
    );
    // Bounded, not forever: three attempts, each ended by its deadline (the counts below).
    eprintln!("gave up after {took:?}");
    let s = b.stats();
    assert_eq!(s.timeouts, 3);
    assert_eq!(s.retries, 2);
    assert_eq!(s.failures, 1);
    assert!(b.ping(1).is_ok());
    assert_eq!(emu.stats().dropped, 3);
}

#[test]
fn corrupted_checksums_are_counted_and_refused() {
    let emu = emulator(&[1]);
    emu.set_faults(Faults {
        corrupt_checksum: Rule::always(&[1]),
        ..Faults::default()
    });
    let mut b = bus(&emu);
    let e = b.ping(1).unwrap_err();
    assert!(
        matches!(
            e,
            bear::BearError::NoReply {
                last: LastSeen::Bad(bear::packet::DecodeError::Checksum { id: 1, .. }),
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("checksum mismatch"), "{e}");
    assert_eq!(b.stats().checksum_errors, 3);
    // Half the replies corrupted: retries recover.
    emu.set_faults(Faults {
        corrupt_checksum: Rule {
            probability: 0.5,
            ids: vec![],
        },
        ..Faults::default()
    });
    let ok = (0..40).filter(|_| b.ping(1).is_ok()).count();
    assert!(ok >= 30, "only {ok}/40 pings recovered with 2 retries");
}

#[test]
fn wrong_ids_are_ignored_and_counted() {
    let emu = emulator(&[1, 2]);
    emu.set_faults(Faults {
        wrong_id: Rule::always(&[1]),
        ..Faults::default()
    });
    let mut b = bus(&emu);
    let e = b.ping(1).unwrap_err();
    assert!(
        matches!(
            e,
            bear::BearError::NoReply {
                id: 1,
                last: LastSeen::WrongId(0x41),
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(b.stats().wrong_id, 3);
    // In a bulk cycle only the offending device fails.
    let mut c = BulkCycle::new(&[1, 2], &READ, &[]).unwrap();
    assert_eq!(b.bulk(&mut c).unwrap(), 1);
    assert_eq!(c.replies()[0], DeviceReply::Failed(ReplyFault::NoReply));
    assert!(matches!(c.replies()[1], DeviceReply::Ok(_)));
}

#[test]
fn delayed_replies_time_out_then_recover() {
    let emu = emulator(&[1]);
    // Longer than all three attempts (3 x 20 ms): BEAR replies carry no sequence number, so a
    // reply that is late by less than the retry window would be taken for the retry's reply.
    emu.set_faults(Faults {
        delay: Rule::always(&[1]),
        delay_us: 150_000,
        ..Faults::default()
    });
    let mut b = bus(&emu);
    let e = b.ping(1).unwrap_err();
    assert!(matches!(e, bear::BearError::NoReply { id: 1, .. }), "{e}");
    assert!(b.stats().timeouts >= 3);
    emu.set_faults(Faults::default());
    std::thread::sleep(Duration::from_millis(400));
    // Late replies of the failed attempts are discarded, the next transaction is clean.
    let mut v = [RegValue::U32(0)];
    b.read_config(1, &[ConfigReg::Id], &mut v).unwrap();
    assert_eq!(v[0], RegValue::U32(1));
}

#[test]
fn error_bits_separate_warnings_from_faults() {
    let emu = emulator(&[1, 2]);
    emu.set_faults(Faults {
        error_bits: vec![(1, 0x02), (2, 0x08)],
        ..Faults::default()
    });
    let mut b = bus(&emu);
    let p1 = b.ping(1).unwrap();
    assert_eq!(p1.error, ErrorByte(0x82));
    assert!(!p1.error.has_fault() && p1.error.warnings() == ErrorByte::OVERHEAT);
    let p2 = b.ping(2).unwrap();
    assert!(p2.error.has_fault() && p2.error.is_estop());
    let s = b.stats();
    assert_eq!((s.warning_replies, s.fault_replies), (1, 1));
    // Bring-up refuses the faulted actuator and names it.
    let exp = |id: u8, n: &str| Expected {
        id,
        name: n.into(),
        mode: None,
    };
    let e = check_chain(&mut b, "upper", &[exp(1, "neck_pan"), exp(2, "neck_tilt")]).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("actuator ID 2 (neck_tilt) reports a fault: watchdog/e-stop fault"),
        "{msg}"
    );
    assert!(!msg.contains("ID 1"), "{msg}");
}

#[test]
fn missing_actuator_at_bring_up_is_refused_by_id() {
    let emu = emulator(&[1, 2, 3, 4]);
    emu.set_faults(Faults {
        missing: vec![3],
        ..Faults::default()
    });
    let mut b = bus(&emu);
    let names = ["a", "b", "c", "d"];
    let exp: Vec<Expected> = (1..=4)
        .map(|i| Expected {
            id: i,
            name: names[i as usize - 1].into(),
            mode: None,
        })
        .collect();
    let e = check_chain(&mut b, "lower", &exp).unwrap_err();
    assert_eq!(e.missing_ids(), vec![3]);
    let msg = e.to_string();
    assert!(
        msg.starts_with("bring-up of chain lower refused: actuator ID 3 (c) missing"),
        "{msg}"
    );
    // Wrong mode is also refused.
    emu.set_faults(Faults::default());
    let exp3: Vec<Expected> = exp
        .iter()
        .cloned()
        .map(|mut e| {
            e.mode = Some(Mode::DirectForce);
            e
        })
        .collect();
    let e = check_chain(&mut b, "lower", &exp3).unwrap_err();
    assert_eq!(e.problems.len(), 4);
    assert!(
        e.to_string()
            .contains("mode register is 0, expected DirectForce (3)")
    );
    for id in 1..=4 {
        b.write_config(id, &[(ConfigReg::Mode, RegValue::U32(3))])
            .unwrap();
    }
    let found = check_chain(&mut b, "lower", &exp3).unwrap();
    assert_eq!(found.len(), 4);
    assert_eq!(found[0].current_limit, 40.0);
}

#[test]
fn garbage_bytes_are_skipped() {
    let emu = emulator(&[1, 2, 3]);
    emu.set_faults(Faults {
        garbage: Rule::always(&[]),
        ..Faults::default()
    });
    let mut b = bus(&emu);
    for _ in 0..20 {
        b.ping(2).unwrap();
    }
    let mut c = BulkCycle::new(&[1, 2, 3], &READ, &WRITE).unwrap();
    for _ in 0..20 {
        assert_eq!(b.bulk(&mut c).unwrap(), 3);
    }
    assert!(b.stats().garbage_bytes >= 40 * 5, "{:?}", b.stats());
    assert_eq!(b.stats().failures, 0);
}

#[test]
fn one_bad_motor_does_not_spoil_the_bulk_cycle() {
    let emu = emulator(&[1, 2, 3, 4, 5]);
    emu.set_faults(Faults {
        corrupt_checksum: Rule::always(&[2]),
        missing: vec![4],
        ..Faults::default()
    });
    let mut b = bus(&emu);
    let mut c = BulkCycle::new(&[1, 2, 3, 4, 5], &READ, &WRITE).unwrap();
    assert_eq!(b.bulk(&mut c).unwrap(), 3);
    let r = c.replies();
    assert!(matches!(r[0], DeviceReply::Ok(_)));
    assert_eq!(r[1], DeviceReply::Failed(ReplyFault::Checksum));
    assert!(matches!(r[2], DeviceReply::Ok(_)));
    assert_eq!(r[3], DeviceReply::Failed(ReplyFault::NoReply));
    assert!(matches!(r[4], DeviceReply::Ok(_)));
    let s = b.stats();
    assert_eq!(s.bulk_device_failures, 2);
    assert_eq!(s.checksum_errors, 1);
    assert_eq!(s.timeouts, 1);
    assert_eq!(c.read_value(1, 0), None);
    assert!(c.read_value(4, 0).is_some());
}

#[test]
fn second_opener_of_the_port_is_refused() {
    let emu = emulator(&[1]);
    let _first = SerialTransport::open(&emu.path, 8_000_000).unwrap();
    let Err(e) = SerialTransport::open(&emu.path, 8_000_000) else {
        panic!("second open of {} succeeded", emu.path);
    };
    assert!(matches!(e, bear::OpenError::Busy { .. }), "{e}");
    assert!(e.to_string().contains("already in use"), "{e}");
}

#[test]
fn watchdog_damps_a_silent_host_and_reports_bit_3() {
    let emu = emulator(&[1]);
    let mut b = bus(&emu);
    b.write_config(1, &[(ConfigReg::WatchdogTimeout, RegValue::U32(30))])
        .unwrap();
    b.set_torque_enable(1, TorqueEnable::Enabled).unwrap();
    // Keep talking: no trip.
    for _ in 0..10 {
        assert!(!b.ping(1).unwrap().error.has_fault());
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(80));
    let p = b.ping(1).unwrap();
    assert!(p.error.is_estop(), "{}", p.error);
    let mut te = [RegValue::U32(0)];
    b.read_status(1, &[StatusReg::TorqueEnable], &mut te)
        .unwrap();
    assert_eq!(te[0], RegValue::U32(2), "reads 2 (error) while faulted");
    assert_eq!(emu.model().device(1).unwrap().torque_enable(), 3);
    // Disable clears it (AOS recovery: torque_enable = 0, then re-ping).
    b.set_torque_enable(1, TorqueEnable::Disabled).unwrap();
    assert!(b.ping(1).unwrap().error.is_ok());
}

#[test]
fn bytes_delayed_inside_a_frame() {
    let emu = emulator(&[1, 2]);
    // A 3 ms pause half-way through each reply, inside the 20 ms margin: reassembled.
    emu.set_faults(Faults {
        stutter: Rule::always(&[]),
        stutter_us: 3_000,
        ..Faults::default()
    });
    let mut b = bus(&emu);
    let mut v = [RegValue::U32(0)];
    b.read_config(2, &[ConfigReg::Id], &mut v).unwrap();
    assert_eq!(v[0], RegValue::U32(2));
    let mut c = BulkCycle::new(&[1, 2], &READ, &WRITE).unwrap();
    assert_eq!(b.bulk(&mut c).unwrap(), 2);
    assert_eq!(b.stats().failures, 0);
    // A pause past every deadline: the half frame is dropped, the error is bounded and clear.
    emu.set_faults(Faults {
        stutter: Rule::always(&[1]),
        stutter_us: 100_000,
        ..Faults::default()
    });
    let e = b.ping(1).unwrap_err();
    assert!(
        matches!(
            e,
            bear::BearError::NoReply {
                id: 1,
                last: LastSeen::Silence,
                ..
            }
        ),
        "{e}"
    );
    emu.set_faults(Faults::default());
    std::thread::sleep(Duration::from_millis(400));
    assert!(b.ping(1).is_ok());
}
