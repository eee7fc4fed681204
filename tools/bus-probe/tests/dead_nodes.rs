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
