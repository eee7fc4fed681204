//! 20 SIGKILL/restart cycles of a real iceoryx2 peer under the supervisor: every restarted peer
//! re-creates its publisher and is seen publishing (readiness), no dead node survives a cycle,
//! and after `down` nothing with the test's prefix is left in /dev/shm.
//!
//! The peer is this test binary itself, re-run with `ARTEMIS_TEST_PEER=1 --ignored` (see
//! `peer_process`).

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::ControllerStatus;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_artemis");

/// Not a test on its own: with `ARTEMIS_TEST_PEER=1` it is the supervised peer process.
/// Ignored so that normal runs do not count it as a passing test; the parent selects it with
/// `--ignored --exact peer_process`.
#[test]
#[ignore = "run by the supervisor cycles test as its child process"]
fn peer_process() {
    if std::env::var_os("ARTEMIS_TEST_PEER").is_none() {
        return;
    }
    let bus = Bus::open("test-peer", &BusConfig::from_env()).unwrap();
    let mut publisher = bus.publisher::<ControllerStatus>().unwrap();
    let mut s = ControllerStatus::default();
    while bus.sleep(Duration::from_millis(1)) {
        s.tick += 1;
        publisher.publish(&s).unwrap();
    }
}

fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn twenty_kill_restart_cycles_leave_no_dead_nodes_or_stale_shared_memory() {
    let cfg = BusConfig::unique_for_test("supcyc");
    let dir = std::env::temp_dir().join(format!("artemis-sup-{}-buscycles", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let exe = std::env::current_exe().unwrap();
    let profile = format!(
        r#"
[[process]]
name = "peer"
command = [{exe:?}, "--ignored", "--exact", "peer_process", "--nocapture", "--test-threads=1"]
ready = {{ kind = "service", service = "artemis/controller_status", timeout_ms = 10000 }}
env = {{ ARTEMIS_TEST_PEER = "1" }}
"#
    );
    let path = dir.join("profile.toml");
    std::fs::write(&path, profile).unwrap();
    let mut up = Command::new(BIN)
        .arg("--run-dir")
        .arg(&dir)
        .args(["up", "--profile"])
        .arg(&path)
        .env("ARTEMIS_IOX_PREFIX", &cfg.prefix)
        .stdout(Stdio::from(
            std::fs::File::create(dir.join("up.out")).unwrap(),
        ))
        .stderr(Stdio::from(
            std::fs::File::create(dir.join("up.err")).unwrap(),
        ))
        .spawn()
        .unwrap();
    let cli = |args: &[&str]| {
        Command::new(BIN)
            .arg("--run-dir")
            .arg(&dir)
            .args(args)
            .output()
            .unwrap()
    };
    let log = || std::fs::read_to_string(dir.join("up.out")).unwrap_or_default();
    let t0 = Instant::now();
    while !cli(&["status"]).status.success()
        || !String::from_utf8_lossy(&cli(&["status"]).stdout).contains("running")
    {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "peer never ready:\n{}",
            log()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    for cycle in 0..20 {
        let o = cli(&["kill", "peer"]);
        assert!(
            o.status.success(),
            "cycle {cycle}: {}",
            String::from_utf8_lossy(&o.stdout)
        );
        // Restart waits until the new peer is seen publishing: its publisher was re-created.
        let o = cli(&["restart", "peer"]);
        assert!(
            o.status.success(),
            "cycle {cycle}: restarted peer did not reconnect: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            log()
        );
        let census = artemis_bus::node_census(&cfg).unwrap();
        assert!(
            census.dead.is_empty(),
            "cycle {cycle}: dead nodes left: {census:?}"
        );
        assert_eq!(
            census.alive.len(),
            2,
            "cycle {cycle}: supervisor and one peer: {census:?}"
        );
    }
    assert!(cli(&["down"]).status.success());
    let t0 = Instant::now();
    while up.try_wait().unwrap().is_none() {
        assert!(t0.elapsed() < Duration::from_secs(20));
        std::thread::sleep(Duration::from_millis(20));
    }
    let census = artemis_bus::node_census(&cfg).unwrap();
    assert!(
        census.alive.is_empty() && census.dead.is_empty(),
        "{census:?}"
    );
    // iceoryx2 keeps one persistent segment per prefix on purpose (the node counter,
    // `*.global_mgmt`); anything else would be a leak.
    let left = shm_files(&cfg.prefix);
    let (persistent, stale): (Vec<_>, Vec<_>) =
        left.into_iter().partition(|n| n.ends_with(".global_mgmt"));
    assert!(stale.is_empty(), "stale shared memory: {stale:?}");
    assert!(persistent.len() <= 1, "{persistent:?}");
    for f in persistent {
        let _ = std::fs::remove_file(format!("/dev/shm/{f}"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
