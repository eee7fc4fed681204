//! `artemis-controller --export-qp` on a lockstep BALANCE run (docs/QP-EXPORT.md): the controller writes
//! one JSON Lines record per whole-body QP it solves, and the offline bench
//! (`artemis-qp-bench`), rebuilding the problems from the file the way the controller solves
//! them, reproduces every one of the controller's solutions bit for bit.

use std::process::Command;
use std::time::Duration;

use artemis_integration::{Record, Stack, binary, repo_root};
use artemis_msgs::{FsmState, SafetyState};

#[test]
fn the_export_flag_writes_every_qp_and_the_bench_reproduces_the_solutions() {
    let ticks = 3000;
    let mut s = Stack::new("qpexport");
    let file = s.dir().join("qps.jsonl");
    let path = file.display().to_string();
    s.spawn_lockstep(ticks, &["--export-qp", path.as_str()]);
    let mut rec = Record::default();
    let last = s.run_until(Duration::from_secs(600), &mut rec, |t| {
        t.header.seq >= ticks
    });
    assert!(last.is_some(), "sim did not finish: {}", s.log("sim"));
    assert_eq!(s.wait_exit("sim", Duration::from_secs(30)), Some(0));
    let st = rec
        .controller
        .iter()
        .rev()
        .find(|c| c.tick <= ticks)
        .expect("controller status");
    assert_eq!(st.state(), Ok(FsmState::Balance), "{}", s.log("controller"));
    assert!(
        rec.safety
            .iter()
            .filter(|x| x.tick <= ticks)
            .all(|x| x.state() == Ok(SafetyState::Ok))
    );
    let solves = st.wbc_solves;
    assert!(solves > 300, "only {solves} QPs solved");
    // The file is complete once the controller has stopped (the writer drains at exit).
    s.signal("controller", nix::sys::signal::Signal::SIGTERM);
    assert_eq!(
        s.wait_exit("controller", Duration::from_secs(30)),
        Some(0),
        "{}",
        s.log("controller")
    );
    assert!(
        s.log("controller").contains("QPs to") && s.log("controller").contains("(0 dropped"),
        "{}",
        s.log("controller")
    );
    let text = std::fs::read_to_string(&file).expect("export file");
    let lines: Vec<&str> = text.lines().collect();
    // Every QP up to the controller's stop (a few more than the status we read last).
    assert!(
        lines.len() as u64 >= solves && lines.len() as u64 <= solves + 50,
        "{} records for {solves} solves",
        lines.len()
    );
    for (i, l) in lines.iter().enumerate() {
        let v: serde_json::Value = serde_json::from_str(l).expect("a JSON record");
        assert_eq!(v["format"], "artemis-wbc-qp/1");
        assert_eq!(v["seq"], i as u64, "record {i}");
        assert_eq!((v["n"].as_u64(), v["m"].as_u64()), (Some(84), Some(162)));
        assert_eq!(v["status"], "Solved", "record {i}");
    }
    // The bench reproduces the controller's solutions from the file alone.
    let json = s.dir().join("bench.json");
    let out = Command::new(binary("artemis-qp-bench"))
        .arg(&file)
        .arg("--json")
        .arg(&json)
        .current_dir(repo_root())
        .output()
        .expect("artemis-qp-bench");
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{table}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let n = lines.len();
    assert!(
        table.contains(&format!("| {n}/{n} |")),
        "not every solution reproduced bit for bit:\n{table}"
    );
}
