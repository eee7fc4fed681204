//! `artemis-imu` as a real process against the CV7 emulator on a pseudo-terminal.

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::ImuSample;
use cv7_emulator::{Cv7Model, Emulator, Faults, spawn};

const EXE: &str = env!("CARGO_BIN_EXE_artemis-imu");
const REPO_CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/hw.toml");

/// The repository's hw.toml on the emulator's port, removed when the test ends.
fn config(emu: &Emulator, tag: &str) -> tempfile::TempPath {
    let text = std::fs::read_to_string(REPO_CONFIG)
        .unwrap()
        .replace("/dev/artemis-imu", &emu.path);
    let p = tempfile::Builder::new()
        .prefix(&format!("artemis-imu-{tag}-"))
        .suffix(".toml")
        .tempfile()
        .unwrap()
        .into_temp_path();
    std::fs::write(&p, text).unwrap();
    p
}

fn start(cfg: &std::path::Path, prefix: &BusConfig) -> Child {
    Command::new(EXE)
        .arg("--config")
        .arg(cfg)
        .args(["--bus-prefix", &prefix.prefix])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn finish(mut c: Child) -> String {
    let _ = Command::new("kill")
        .args(["-TERM", &c.id().to_string()])
        .status();
    let t0 = Instant::now();
    while c.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(5) {
            let _ = c.kill();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut err = String::new();
    c.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    err
}

/// Samples received during `window`.
fn count(sub: &mut artemis_bus::Subscriber<ImuSample>, window: Duration) -> (usize, ImuSample) {
    let t0 = Instant::now();
    let mut n = 0;
    let mut last = ImuSample::default();
    while t0.elapsed() < window {
        while let Ok(Some(s)) = sub.receive() {
            n += 1;
            last = s;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    (n, last)
}

/// Waits (up to a generous 30 s) for `n` samples; checks they are in publish order and prints
/// the rate seen.
fn collect(sub: &mut artemis_bus::Subscriber<ImuSample>, n: usize) -> Vec<ImuSample> {
    let t0 = Instant::now();
    let mut got = Vec::with_capacity(n);
    while got.len() < n {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "only {} of {n} samples",
            got.len()
        );
        while let Ok(Some(s)) = sub.receive() {
            got.push(s);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    for w in got.windows(2) {
        assert!(
            w[1].header.seq > w[0].header.seq && w[1].robot_time_ns >= w[0].robot_time_ns,
            "out of order: {:?} then {:?}",
            w[0].header,
            w[1].header
        );
    }
    eprintln!(
        "{} samples in {:?} ({:.0} Hz as received)",
        got.len(),
        t0.elapsed(),
        got.len() as f64 / t0.elapsed().as_secs_f64()
    );
    got
}

#[test]
fn publishes_500hz_and_goes_quiet_when_the_stream_stalls() {
    let emu = spawn(Cv7Model::new(9)).unwrap();
    let cfg = config(&emu, "run");
    let prefix = BusConfig::unique_for_test("imu");
    let child = start(&cfg, &prefix);
    let bus = Bus::open("imu_test", &prefix).unwrap();
    let mut sub = bus.subscriber::<ImuSample>().unwrap();
    let t0 = Instant::now();
    while sub.receive().unwrap().is_none() {
        assert!(t0.elapsed() < Duration::from_secs(20), "no IMU sample");
        std::thread::sleep(Duration::from_millis(5));
    }
    // The rate is configured (checked in the log below) and measured on hardware, not here:
    // 250 samples arrive, in order.
    let got = collect(&mut sub, 250);
    let last = *got.last().unwrap();
    // At rest-ish: +g up, a unit quaternion, small rates.
    assert!((last.accel[2] - 9.8).abs() < 0.1, "{:?}", last.accel);
    let qn: f64 = last.quat.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((qn - 1.0).abs() < 1e-6);
    assert!(last.gyro.iter().all(|g| g.abs() < 0.5));

    emu.set_faults(Faults {
        stall: true,
        ..Faults::default()
    });
    std::thread::sleep(Duration::from_millis(100));
    // Drop what was published before the stall took effect.
    let _ = sub.latest();
    let (n, _) = count(&mut sub, Duration::from_millis(300));
    assert_eq!(n, 0, "samples published while the stream is stalled");
    emu.set_faults(Faults::default());
    collect(&mut sub, 100);
    let err = finish(child);
    assert!(
        err.contains("base 1000 Hz / decimation 2 = 500 Hz"),
        "{err}"
    );
    assert!(err.contains("IMU stream stale"), "{err}");
    assert!(err.contains("stream back after"), "{err}");
}

#[test]
fn silent_imu_refuses_to_start() {
    let mut m = Cv7Model::new(9);
    m.faults.silent = true;
    let emu = spawn(m).unwrap();
    let cfg = config(&emu, "silent");
    let child = start(&cfg, &BusConfig::unique_for_test("imu_silent"));
    let err = finish_wait(child);
    assert!(
        err.contains("configuring the CV7") && err.contains("did not answer ping"),
        "{err}"
    );
}

fn finish_wait(mut c: Child) -> String {
    let t0 = Instant::now();
    while c.try_wait().unwrap().is_none() {
        assert!(t0.elapsed() < Duration::from_secs(10), "did not exit");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut err = String::new();
    c.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    err
}
