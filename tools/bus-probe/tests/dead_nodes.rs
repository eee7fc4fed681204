//! A publisher process killed with SIGKILL leaves a dead node; cleanup removes it and a
//! restarted publisher reconnects. Repeated, nothing accumulates.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig, cleanup_dead_nodes, node_census};
use artemis_msgs::JointCommand;

fn spawn_publisher(prefix: &str) -> Child {
    Command::new(env!("CARGO_BIN_EXE_artemis-bus-probe"))
        .args([
            "--bus-prefix",
            prefix,
            "pub",
            "joint_command",
            "--count",
            "1000000",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn wait_for(mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(10) {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

#[test]
fn killed_publishers_are_cleaned_up_and_replaced_repeatedly() {
    let cfg = BusConfig::unique_for_test("dead");
    let bus = Bus::open("observer", &cfg).unwrap();
    let mut sub = bus.subscriber::<JointCommand>().unwrap();
    // More cycles than the service has publisher slots (4): without cleanup the fifth
    // restart could not create its publisher.
    for cycle in 0..8 {
        let mut child = spawn_publisher(&cfg.prefix);
        assert!(
            wait_for(|| sub.receive().unwrap().is_some()),
            "cycle {cycle}: no data from the new publisher"
        );
        child.kill().unwrap(); // SIGKILL: no cleanup by the process itself
        child.wait().unwrap(); // reap it, or it counts as alive (zombie)
        let census = node_census(&cfg).unwrap();
        assert_eq!(census.dead, vec!["bus_probe".to_string()], "cycle {cycle}");
        let report = cleanup_dead_nodes(&cfg).unwrap();
        assert_eq!(report.cleaned, 1, "cycle {cycle}");
        assert_eq!(report.failed, 0);
        let census = node_census(&cfg).unwrap();
        assert!(census.dead.is_empty(), "cycle {cycle}: {census:?}");
        assert_eq!(census.alive, vec!["observer".to_string()]);
        while sub.receive().unwrap().is_some() {}
    }
}

/// The bus's entries in /dev/shm.
fn shm_entries(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix))
        .collect()
}

#[test]
fn an_empty_bus_leaves_nothing_in_dev_shm_once_removed() {
    let cfg = BusConfig::unique_for_test("empty");
    let bus = Bus::open("observer", &cfg).unwrap();
    let publisher = bus.publisher::<JointCommand>().unwrap();
    assert!(!shm_entries(&cfg.prefix).is_empty());
    // Not while a node is registered.
    assert!(!artemis_bus::remove_empty_bus(&cfg).unwrap());
    drop(publisher);
    drop(bus);
    // iceoryx2 keeps its node counter for the prefix after the last node has gone.
    let left = shm_entries(&cfg.prefix);
    assert!(
        left.len() == 1 && left[0].ends_with(".global_mgmt"),
        "{left:?}"
    );
    assert!(artemis_bus::remove_empty_bus(&cfg).unwrap());
    assert_eq!(shm_entries(&cfg.prefix), Vec::<String>::new());
    // A bus opened again on the prefix works.
    let bus = Bus::open("observer", &cfg).unwrap();
    drop(bus);
    assert!(artemis_bus::remove_empty_bus(&cfg).unwrap());
}
