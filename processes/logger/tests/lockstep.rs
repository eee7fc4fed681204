//! The logger against the real process set: lockstep sim, safety and controller (other
//! packages' binaries, from the same target directory; a workspace `cargo test` builds them).
//! The logger attaches mid-run and is stopped with SIGTERM 60 s of sim time later.
//!
//! The lockstep sim runs as fast as controller and safety answer (several kHz) and does not wait
//! for the logger; the logger's deep recorder queues (`Bus::open_recorder`, 1024 samples) absorb
//! that. One test checks that every missing sample is accounted for (file count + reported
//! missing = the sequence range), the strict one that nothing is missing over 60 s.

use artemis_bus::{Bus, BusConfig};
use artemis_log::encode::topic;
use artemis_log::read::read_file;
use artemis_msgs::{
    ControllerStatus, ImuSample, JointCommand, JointState, SafetyStatus, SimGroundTruth,
};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const LOGGER: &str = env!("CARGO_BIN_EXE_artemis-logger");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn sibling(name: &str, package: &str) -> PathBuf {
    let p = PathBuf::from(LOGGER).with_file_name(name);
    assert!(
        p.exists(),
        "{} not built: run the workspace tests (cargo test --workspace) or `cargo build -p {package}` first",
        p.display()
    );
    p
}

/// The process set on its own bus; killed on drop, then the bus's files are removed (the test's
/// own node is declared after this, so it is gone by then).
struct Procs(Vec<Child>, BusConfig);
impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = artemis_bus::cleanup_dead_nodes(&self.1);
        let _ = artemis_bus::remove_empty_bus(&self.1);
    }
}

fn stop(c: &mut Child) -> std::process::ExitStatus {
    kill(Pid::from_raw(c.id() as i32), Signal::SIGTERM).unwrap();
    let t0 = Instant::now();
    loop {
        if let Some(s) = c.try_wait().unwrap() {
            return s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no exit after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Newest joint-state tick seen on the bus.
fn wait_tick(sub: &mut artemis_bus::Subscriber<JointState>, tick: u64, procs: &mut Procs) {
    let t0 = Instant::now();
    let mut last = 0;
    while last < tick {
        if let Ok(Some(j)) = sub.latest() {
            last = j.header.seq;
        }
        for c in &mut procs.0 {
            if let Ok(Some(s)) = c.try_wait() {
                panic!("a process exited early: {s:?}");
            }
        }
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "sim stuck at tick {last}"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn logger_attached_mid_run_to_the_lockstep_process_set_accounts_for_every_sample() {
    run(false);
}

#[test]
fn logger_attached_mid_run_to_the_lockstep_process_set_drops_nothing_over_60_s() {
    run(true);
}

fn run(strict: bool) {
    let cfg = BusConfig::unique_for_test("loglock");
    let dir = std::env::temp_dir().join(format!("artemis-logger-lockstep-{}", cfg.prefix));
    std::fs::create_dir_all(&dir).unwrap();
    let spawn = |bin: PathBuf, args: &[&str], log: &str| {
        Command::new(bin)
            .args(args)
            .current_dir(ROOT)
            .env("ARTEMIS_IOX_PREFIX", &cfg.prefix)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join(log)).unwrap())
            .spawn()
            .unwrap()
    };
    let mut procs = Procs(
        vec![
            spawn(
                sibling("artemis-sim", "artemis-sim-process"),
                &["--lockstep", "--max-ticks", "200000", "--status-every", "0"],
                "sim.log",
            ),
            spawn(
                sibling("artemis-safety", "artemis-safety-process"),
                &["--config", "config/safety.toml", "--lockstep"],
                "safety.log",
            ),
            spawn(
                sibling("artemis-controller", "artemis-controller-process"),
                &["--lockstep"],
                "controller.log",
            ),
        ],
        cfg.clone(),
    );
    let bus = Bus::open("logger_lockstep_test", &cfg).unwrap();
    let mut js = bus.subscriber::<JointState>().unwrap();
    wait_tick(&mut js, 2000, &mut procs);

    let out = dir.join("lockstep.mcap");
    let logger = Command::new(LOGGER)
        .arg("--output")
        .arg(&out)
        // As `config/launch/sim-logged.toml` starts it.
        .args(["--rt-priority", "10"])
        .current_dir(ROOT)
        .env("ARTEMIS_IOX_PREFIX", &cfg.prefix)
        .stderr(std::fs::File::create(dir.join("logger.log")).unwrap())
        .spawn()
        .unwrap();
    // Killed on any early return or failed assertion, like the rest of the set.
    procs.0.push(logger);
    // Let it attach, then 60 s of sim time.
    std::thread::sleep(Duration::from_millis(500));
    let mut start = 0;
    if let Ok(Some(j)) = js.latest() {
        start = j.header.seq;
    }
    // The logger's first sample may come a few hundred ticks after `start` (it is still
    // subscribing while the lockstep set runs on), so run 2 s past the 60 s that must be logged.
    wait_tick(&mut js, start + 62_000, &mut procs);
    let status = stop(procs.0.last_mut().unwrap());
    let logs = std::fs::read_to_string(dir.join("logger.log")).unwrap_or_default();
    assert!(status.success(), "{status:?}\n{logs}");

    let log = read_file(&out).unwrap();
    assert!(log.complete, "{:?}", log.truncated);
    assert!(
        log.channels
            .values()
            .all(|c| c.schema_encoding == "jsonschema")
    );
    let summary = log.metadata(artemis_log::SUMMARY_METADATA).unwrap();
    for t in [
        topic::<JointState>(),
        topic::<SimGroundTruth>(),
        topic::<ImuSample>(),
        topic::<JointCommand>(),
        topic::<SafetyStatus>(),
        topic::<ControllerStatus>(),
    ] {
        let seqs: Vec<u64> = log
            .json(t)
            .iter()
            .map(|(_, v)| v["seq"].as_u64().unwrap())
            .collect();
        assert!(!seqs.is_empty(), "{t}: nothing logged\n{logs}");
        assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{t}: out of order");
        let n = seqs.len() as u64;
        let range = seqs[n as usize - 1] - seqs[0] + 1;
        let missing: u64 = summary[&format!("{t}.missing")].parse().unwrap();
        assert_eq!(n + missing, range, "{t}: drops not accounted for\n{logs}");
        assert_eq!(summary[&format!("{t}.count")], n.to_string());
        if strict {
            assert_eq!(missing, 0, "{t}: dropped\n{logs}");
        }
    }
    let ticks: Vec<u64> = log
        .json(topic::<JointState>())
        .iter()
        .map(|(_, v)| v["seq"].as_u64().unwrap())
        .collect();
    assert!(ticks[0] > 2000, "attached mid-run");
    let span = ticks[ticks.len() - 1] - ticks[0];
    assert!(span >= 60_000, "{span} ticks logged = 60 s of sim time");
    // Kept for a look when an assertion fails; a passing run leaves nothing behind.
    let _ = std::fs::remove_dir_all(&dir);
}
