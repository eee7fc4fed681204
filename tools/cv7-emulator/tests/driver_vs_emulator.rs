//! The real `mip` CV7 driver against the emulator over a pseudo-terminal.

use std::time::{Duration, Instant};

use cv7_emulator::{Cv7Model, Faults, spawn};
use mip::{AckCode, Cv7, Cv7Config, MipError, SerialTransport};

fn cfg() -> Cv7Config {
    Cv7Config {
        reply_timeout: Duration::from_millis(100),
        retries: 2,
    }
}

fn open(path: &str) -> Cv7<SerialTransport> {
    Cv7::new(SerialTransport::open(path, 115_200).unwrap(), cfg())
}

/// Reads `n` samples (fails after a generous 30 s), checking each; returns the device's
/// reference times.
fn stream(imu: &mut Cv7<SerialTransport>, n: usize) -> Vec<u64> {
    let t0 = Instant::now();
    let mut stamps = Vec::with_capacity(n);
    while stamps.len() < n {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "only {} of {n} samples",
            stamps.len()
        );
        if let Some(s) = imu
            .read_sample(Instant::now() + Duration::from_millis(50))
            .unwrap()
        {
            assert!(s.complete());
            let q = s.quaternion_wxyz;
            let norm = q.iter().map(|x| x * x).sum::<f32>().sqrt();
            assert!((norm - 1.0).abs() < 1e-4);
            let g = s.acceleration.iter().map(|x| x * x).sum::<f32>().sqrt();
            assert!((g - 9.80665).abs() < 0.01, "|a| = {g}");
            stamps.push(s.reference_time_ns.expect("timestamp field configured"));
        }
    }
    eprintln!("{n} samples in {:?}", t0.elapsed());
    stamps
}

#[test]
fn configures_500hz_filter_stream_from_base_rate() {
    let emu = spawn(Cv7Model::new(3)).unwrap();
    let mut imu = open(&emu.path);
    let (info, setup) = imu.configure_filter_stream(500).unwrap();
    assert_eq!(info.model(), "3DM-CV7-AHRS");
    assert_eq!(setup.base_rate_hz, 1000);
    assert_eq!(setup.decimation, 2);
    assert_eq!(setup.rate_hz, 500.0);
    assert!(setup.with_timestamp);
    assert_eq!(emu.model().format.len(), 4);
    // The rate by the device's own clock, which load on this machine cannot change: samples
    // in order and never closer than 2 ms (the emulator drops a backlog, so gaps may be longer).
    let stamps = stream(&mut imu, 200);
    let min_gap = stamps.windows(2).map(|w| w[1] as i64 - w[0] as i64).min();
    assert!(
        min_gap.is_some_and(|g| (1_999_000..=2_001_000).contains(&g)),
        "smallest reference-time step {min_gap:?} ns, 500 Hz is 2 ms"
    );
}

#[test]
fn other_base_rate_gives_other_decimation() {
    let mut m = Cv7Model::new(3);
    m.base_rate_hz = 500;
    let emu = spawn(m).unwrap();
    let mut imu = open(&emu.path);
    let (_, setup) = imu.configure_filter_stream(500).unwrap();
    assert_eq!(setup.decimation, 1);
    let e = imu.configure_filter_stream(1000).unwrap_err();
    assert!(
        matches!(
            e,
            MipError::Rate {
                base_hz: 500,
                target_hz: 1000
            }
        ),
        "{e}"
    );
}

#[test]
fn nacked_timestamp_field_falls_back() {
    let mut m = Cv7Model::new(3);
    m.faults.nack_fields = vec![0xD5];
    let emu = spawn(m).unwrap();
    let mut imu = open(&emu.path);
    let (_, setup) = imu.configure_filter_stream(500).unwrap();
    assert!(!setup.with_timestamp);
    assert_eq!(imu.stats().nacks, 1);
    let s = imu
        .read_sample(Instant::now() + Duration::from_millis(200))
        .unwrap()
        .unwrap();
    assert_eq!(s.reference_time_ns, None);
    // A NACK is reported with its code.
    let e = imu.set_message_format(0x82, &[(0xD5, 2)]).unwrap_err();
    assert!(matches!(
        e,
        MipError::Nack {
            code: AckCode::InvalidParameter,
            ..
        }
    ));
    assert!(e.to_string().contains("invalid parameter"), "{e}");
}

#[test]
fn silent_device_bounded_retries_then_clear_error() {
    let mut m = Cv7Model::new(3);
    m.faults.silent = true;
    let emu = spawn(m).unwrap();
    let mut imu = open(&emu.path);
    // Bounded: 3 attempts, each ended by its reply timeout (the counts below).
    let t0 = Instant::now();
    let e = imu.ping().unwrap_err();
    eprintln!("gave up after {:?}", t0.elapsed());
    assert!(matches!(e, MipError::NoReply { attempts: 3, .. }), "{e}");
    assert_eq!(
        e.to_string(),
        "IMU did not answer ping (set 0x01 cmd 0x01) after 3 attempts"
    );
    assert_eq!(imu.stats().timeouts, 3);
}

#[test]
fn stalled_stream_reads_none_then_recovers() {
    let emu = spawn(Cv7Model::new(3)).unwrap();
    let mut imu = open(&emu.path);
    imu.configure_filter_stream(500).unwrap();
    assert!(
        imu.read_sample(Instant::now() + Duration::from_millis(200))
            .unwrap()
            .is_some()
    );
    emu.set_faults(Faults {
        stall: true,
        ..Faults::default()
    });
    // Drain what was already in flight, then the stream is stale.
    let t0 = Instant::now();
    while imu
        .read_sample(Instant::now() + Duration::from_millis(20))
        .unwrap()
        .is_some()
    {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "stream did not stall"
        );
    }
    assert!(
        imu.read_sample(Instant::now() + Duration::from_millis(50))
            .unwrap()
            .is_none()
    );
    emu.set_faults(Faults::default());
    assert!(
        imu.read_sample(Instant::now() + Duration::from_millis(200))
            .unwrap()
            .is_some()
    );
}

#[test]
fn corrupt_and_garbage_packets_are_skipped_and_counted() {
    let emu = spawn(Cv7Model::new(3)).unwrap();
    let mut imu = open(&emu.path);
    imu.configure_filter_stream(500).unwrap();
    emu.set_faults(Faults {
        corrupt_probability: 0.3,
        garbage_probability: 0.3,
        drop_probability: 0.1,
        ..Faults::default()
    });
    // Good samples still get through, and the bad ones were seen and dropped.
    stream(&mut imu, 50);
    let s = imu.stats();
    assert!(s.parser.checksum_errors > 0, "{s:?}");
    assert!(s.parser.garbage_bytes > 0, "{s:?}");
    assert_eq!(s.bad_samples, 0);
    assert!(emu.model().stats.corrupted > 0);
}
