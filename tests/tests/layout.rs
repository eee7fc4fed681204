//! A peer built with a different message layout is refused with a clear error (docs/CONTRACT.md).

use std::process::Command;
use std::time::Duration;

use artemis_integration::{Record, Stack, binary, repo_root};

#[test]
fn a_peer_with_another_layout_is_refused_by_the_running_set_and_refuses_it() {
    // The sim creates the joint-state service with this build's layout.
    let mut s = Stack::start_lockstep("layout", 1_000_000, &[]);
    let mut rec = Record::default();
    assert!(
        s.run_until(Duration::from_secs(60), &mut rec, |t| t.header.seq >= 5)
            .is_some(),
        "{}",
        s.log("sim")
    );
    // A subscriber built with another layout is refused, and says why.
    let out = Command::new(binary("artemis-bus-probe"))
        .args(["--skew-layout", "sub", "joint_state"])
        .env("ARTEMIS_IOX_PREFIX", &s.prefix)
        .current_dir(repo_root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("artemis/joint_state") && err.contains("layout") && err.contains("differs"),
        "{err}"
    );

    // The other way round: a controller started against a skewed joint-command service refuses
    // to run, naming the service.
    let mut t = Stack::new("layout2");
    t.spawn(
        "skewed",
        "artemis-bus-probe",
        &["--skew-layout", "pub", "joint_command", "--count", "100000"],
    );
    std::thread::sleep(Duration::from_millis(500));
    t.spawn("controller", "artemis-controller", &[]);
    let code = t.wait_exit("controller", Duration::from_secs(30));
    let log = t.log("controller");
    assert!(
        code.is_some_and(|c| c != 0),
        "controller did not refuse: {log}"
    );
    assert!(
        log.contains("artemis/joint_command") && log.contains("differs"),
        "{log}"
    );
}
