//! `artemis-bus-probe push BODY FX FY FZ DURATION` publishes one `SimPush` that a subscriber
//! (the sim, the logger) receives as sent; out-of-range pushes are refused before sending.

use std::process::Command;
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::SimPush;

fn probe(prefix: &str, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_artemis-bus-probe"))
        .args(["--bus-prefix", prefix, "push"])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn push_subcommand_sends_one_sim_push() {
    let cfg = BusConfig::unique_for_test("push_probe");
    let bus = Bus::open("sim_stand_in", &cfg).unwrap();
    let mut sub = bus.subscriber::<SimPush>().unwrap();
    // Receive while the probe is alive: a publisher's samples go with it.
    let child = Command::new(env!("CARGO_BIN_EXE_artemis-bus-probe"))
        .args([
            "--bus-prefix",
            &cfg.prefix,
            "push",
            "body",
            "40",
            "-5.5",
            "0",
            "0.15",
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let p = loop {
        if let Some(p) = sub.receive().unwrap() {
            break p;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "no push arrived");
        std::thread::sleep(Duration::from_millis(1));
    };
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{out:?}");
    assert_eq!(p.body_name(), Ok("body"));
    assert_eq!(p.force, [40.0, -5.5, 0.0]);
    assert_eq!(p.duration_s, 0.15);
    assert_eq!(p.check(), Ok(()));
    assert_eq!(p.header.seq, 1);

    for (bad, names) in [
        (["body", "nan", "0", "0", "0.1"], "push: "),
        (["body", "1e5", "0", "0", "0.1"], "push: "),
        (["body", "10", "0", "0", "-1"], "push: "),
        (["body", "x", "0", "0", "0.1"], "<FX>"),
    ] {
        // A usage error, as every bad value on an ARTEMIS command line.
        let out = probe(&cfg.prefix, &bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(names), "{bad:?}: {err}");
    }
    std::thread::sleep(Duration::from_millis(50));
    assert!(sub.receive().unwrap().is_none(), "a refused push was sent");
}
