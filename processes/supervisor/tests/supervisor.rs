//! The supervisor binary against dummy child processes (`sleep`, `sh`): start order and
//! readiness, kill/restart/reaping (no zombies after 20 cycles), restart policy, clean stop,
//! and clear errors on bad operator input.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

mod common;
use common::{BIN, Sup};

/// (pid, state) of every process whose parent is `ppid`, from /proc.
fn children_of(ppid: u32) -> Vec<(u32, char)> {
    let mut out = vec![];
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid ...; comm may contain spaces, so split after the last ')'.
        let Some(rest) = stat.rsplit_once(')').map(|x| x.1) else {
            continue;
        };
        let mut f = rest.split_whitespace();
        let state = f.next().and_then(|s| s.chars().next()).unwrap_or('?');
        let parent: u32 = f.next().and_then(|s| s.parse().ok()).unwrap_or(0);
        if parent == ppid {
            out.push((pid, state));
        }
    }
    out
}

fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
        && !std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .unwrap_or_default()
            .rsplit_once(')')
            .is_some_and(|x| x.1.trim_start().starts_with('Z'))
}

const THREE: &str = r#"
[bus]
enabled = false
[[process]]
name = "first"
command = ["sleep", "1000"]
ready = { kind = "delay", ms = 100 }
[[process]]
name = "second"
command = ["sh", "-c", "echo second is ready; exec sleep 1000"]
ready = { kind = "log", pattern = "is ready", timeout_ms = 5000 }
stop_timeout_ms = 1000
[[process]]
name = "third"
command = ["sh", "-c", "trap '' TERM; while true; do sleep 0.05; done"]
restart = { policy = "always", max_restarts = 1 }
stop_timeout_ms = 300
"#;

#[test]
fn starts_in_order_kills_restarts_and_reaps_without_zombies() {
    let sup = Sup::up("cycles", THREE, &[]);
    let s = sup.wait_for("all running", Duration::from_secs(10), |s| {
        s.processes.iter().all(|p| p.state == "running")
    });
    let sup_pid = s.supervisor_pid;
    assert_eq!(sup_pid, sup.child.id());
    let others: Vec<u32> = ["second", "third"]
        .iter()
        .map(|n| Sup::pid(&s, n).unwrap())
        .collect();

    let mut seen = std::collections::HashSet::new();
    for cycle in 0..20 {
        // Kill (SIGKILL): reaped, and not restarted by the policy.
        let o = sup.cli(&["kill", "first"]);
        assert!(
            o.status.success(),
            "cycle {cycle}: kill: {}",
            String::from_utf8_lossy(&o.stdout)
        );
        let s = sup.status().unwrap();
        assert_eq!(Sup::state(&s, "first"), "exited", "cycle {cycle}");
        assert_eq!(Sup::pid(&s, "first"), None);
        assert!(
            children_of(sup_pid).iter().all(|(_, st)| *st != 'Z'),
            "zombie after kill in cycle {cycle}"
        );
        // Restart.
        let o = sup.cli(&["restart", "first"]);
        assert!(
            o.status.success(),
            "cycle {cycle}: restart: {}",
            String::from_utf8_lossy(&o.stdout)
        );
        let s = sup.status().unwrap();
        assert_eq!(Sup::state(&s, "first"), "running");
        let pid = Sup::pid(&s, "first").unwrap();
        assert!(seen.insert(pid), "pid {pid} reused: not a new process");
        // Restart while running (SIGTERM path) on odd cycles.
        if cycle % 2 == 1 {
            let o = sup.cli(&["restart", "first"]);
            assert!(o.status.success());
            let s = sup.status().unwrap();
            assert_ne!(Sup::pid(&s, "first"), Some(pid));
            assert!(!alive(pid), "old instance {pid} still alive after restart");
        }
        // The others were not touched.
        let s = sup.status().unwrap();
        assert_eq!(
            ["second", "third"]
                .iter()
                .map(|n| Sup::pid(&s, n).unwrap())
                .collect::<Vec<_>>(),
            others,
            "cycle {cycle}: restarting `first` touched another process"
        );
    }
    let kids = children_of(sup_pid);
    assert!(kids.iter().all(|(_, st)| *st != 'Z'), "zombies: {kids:?}");
    assert_eq!(kids.len(), 3, "exactly one child per process: {kids:?}");
    let s = sup.status().unwrap();
    assert_eq!(s.processes[0].operator_restarts, 30);
    assert_eq!(
        s.processes[0].restarts, 0,
        "operator restarts are not policy restarts"
    );

    // `third` ignores SIGTERM: down must escalate to SIGKILL and still finish.
    let pids: Vec<u32> = s.processes.iter().filter_map(|p| p.pid).collect();
    let st = sup.down();
    assert!(st.success(), "supervisor exit {st:?}");
    for pid in pids {
        assert!(!alive(pid), "child {pid} survived `down`");
    }
}

#[test]
fn restart_policy_on_failure_gives_up_and_operator_kill_is_not_undone() {
    let profile = r#"
[bus]
enabled = false
[[process]]
name = "steady"
command = ["sleep", "1000"]
restart = { policy = "always", max_restarts = 5, restart_delay_ms = 10 }
[[process]]
name = "flaky"
command = ["sh", "-c", "sleep 0.3; exit 3"]
restart = { policy = "on-failure", max_restarts = 2, restart_delay_ms = 20, max_restart_delay_ms = 100 }
[[process]]
name = "clean"
command = ["sh", "-c", "sleep 0.3; exit 0"]
restart = { policy = "on-failure", max_restarts = 2 }
"#;
    let sup = Sup::up("policy", profile, &[]);
    let s = sup.wait_for("flaky failed", Duration::from_secs(15), |s| {
        Sup::state(s, "flaky") == "failed"
    });
    let flaky = s.processes.iter().find(|p| p.name == "flaky").unwrap();
    assert_eq!(flaky.restarts, 2);
    assert_eq!(flaky.last_exit.as_deref(), Some("exit code 3"));
    let s = sup.wait_for("clean exited", Duration::from_secs(5), |s| {
        Sup::state(s, "clean") == "exited"
    });
    assert_eq!(s.processes[2].restarts, 0, "a clean exit is not a failure");

    // `always` restarts a process that dies on its own (SIGKILL from outside)...
    let pid = Sup::pid(&s, "steady").unwrap();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
    let s = sup.wait_for("steady restarted", Duration::from_secs(5), |s| {
        Sup::pid(s, "steady").is_some_and(|p| p != pid) && Sup::state(s, "steady") == "running"
    });
    assert_eq!(s.processes[0].restarts, 1);
    // ...but not one the operator killed.
    assert!(sup.cli(&["kill", "steady"]).status.success());
    std::thread::sleep(Duration::from_millis(300));
    let s = sup.status().unwrap();
    assert_eq!(Sup::state(&s, "steady"), "exited");
    assert_eq!(s.processes[0].restarts, 1);
    assert!(sup.down().success());
}

#[test]
fn bad_operator_input_gets_a_clear_error_and_nonzero_exit() {
    // No daemon.
    let dir = std::env::temp_dir().join(format!("artemis-sup-{}-none", std::process::id()));
    let o = Command::new(BIN)
        .arg("--run-dir")
        .arg(&dir)
        .arg("status")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no supervisor is running"));
    // Bad profile.
    let o = Command::new(BIN)
        .arg("--run-dir")
        .arg(&dir)
        .args(["up", "--profile", "/nonexistent/profile.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/profile.toml"));
    // Usage errors.
    let o = Command::new(BIN).args(["frobnicate"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = Command::new(BIN).args(["kill"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));

    let sup = Sup::up("badinput", THREE, &[]);
    sup.wait_for("running", Duration::from_secs(10), |s| {
        s.processes.iter().all(|p| p.state == "running")
    });
    let o = sup.cli(&["kill", "controler"]);
    assert_eq!(o.status.code(), Some(1));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("unknown process \"controler\"") && out.contains("first, second, third"),
        "{out}"
    );
    let o = sup.cli(&["kill", "first", "--signal", "USR9"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stdout).contains("unknown signal"));
    let o = sup.cli(&["rearm"]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "re-arm without a bus link must fail"
    );
    // A second daemon on the same run dir is refused.
    let o = Command::new(BIN)
        .arg("--run-dir")
        .arg(&sup.dir)
        .args(["up", "--profile"])
        .arg(sup.dir.join("profile.toml"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already running"));
    // STOP / CONT pause and resume without a restart.
    assert!(
        sup.cli(&["kill", "second", "--signal", "STOP"])
            .status
            .success()
    );
    assert_eq!(Sup::state(&sup.status().unwrap(), "second"), "paused");
    assert!(
        sup.cli(&["kill", "second", "--signal", "CONT"])
            .status
            .success()
    );
    assert_eq!(Sup::state(&sup.status().unwrap(), "second"), "running");
    assert!(sup.down().success());
}

#[test]
fn failed_bring_up_stops_what_was_started_and_exits_nonzero() {
    let profile = r#"
[bus]
enabled = false
[[process]]
name = "ok"
command = ["sleep", "1000"]
[[process]]
name = "broken"
command = ["sh", "-c", "echo 'cannot open model' >&2; exit 7"]
ready = { kind = "log", pattern = "never printed", timeout_ms = 5000 }
"#;
    let mut sup = Sup::up("bringup", profile, &[]);
    let t0 = Instant::now();
    let st = loop {
        if let Some(st) = sup.child.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "supervisor did not give up"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(st.code(), Some(1));
    let out = std::fs::read_to_string(sup.dir.join("up.out")).unwrap();
    assert!(
        out.contains("broken") && out.contains("exit code 7") && out.contains("cannot open model"),
        "{out}"
    );
    assert!(children_of(sup.child.id()).is_empty());
}

#[test]
fn sigterm_to_the_daemon_stops_every_child() {
    let mut sup = Sup::up("sigterm", THREE, &[]);
    let s = sup.wait_for("running", Duration::from_secs(10), |s| {
        s.processes.iter().all(|p| p.state == "running")
    });
    let pids: Vec<u32> = s.processes.iter().filter_map(|p| p.pid).collect();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(sup.child.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .unwrap();
    let t0 = Instant::now();
    let st = loop {
        if let Some(st) = sup.child.try_wait().unwrap() {
            break st;
        }
        assert!(t0.elapsed() < Duration::from_secs(10));
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(st.success());
    for p in pids {
        assert!(!alive(p), "child {p} survived SIGTERM to the supervisor");
    }
}

#[test]
fn with_the_bus_enabled_status_reports_safety_and_rearm_times_out_cleanly() {
    let prefix = format!("atsup{}_", std::process::id());
    let profile = r#"
[[process]]
name = "idle"
command = ["sleep", "1000"]
"#;
    let sup = Sup::up("bus", profile, &[("ARTEMIS_IOX_PREFIX", &prefix)]);
    let s = sup.wait_for("running", Duration::from_secs(10), |s| {
        Sup::state(s, "idle") == "running"
    });
    let safety = s.safety.expect("bus link enabled");
    assert_eq!(safety.state, "unknown");
    assert!(!safety.alive);
    let o = sup.cli(&["rearm"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stdout).contains("no safety status"));
    // No `sim` process (as in the hardware profile): the sim-only commands are refused, saying
    // what to do on the robot instead.
    for args in [
        &["reset"][..],
        &["gantry", "on"],
        &["gantry", "height", "2.0"],
    ] {
        let o = sup.cli(args);
        let out = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {out}");
        assert!(
            out.contains("simulation only") && out.contains("no \"sim\" process"),
            "{args:?}: {out}"
        );
        assert!(out.contains("lab gantry"), "{out}");
    }
    let s = sup.status().expect("status");
    assert_eq!(Sup::state(&s, "idle"), "running", "reset touched a process");
    assert!(sup.cli(&["restart", "idle"]).status.success());
    assert!(sup.down().success());
}

#[test]
fn the_run_folder_it_creates_and_its_control_socket_are_owner_only() {
    use std::os::unix::fs::PermissionsExt;
    let base = std::env::temp_dir().join(format!("artemis-sup-{}-perm", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    // A world-readable parent, as /tmp is: the run folder inside it is new.
    std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o755)).unwrap();
    let run = base.join("run");
    let profile = base.join("profile.toml");
    std::fs::write(
        &profile,
        "[bus]\nenabled = false\n[[process]]\nname = \"idle\"\ncommand = [\"sleep\", \"1000\"]\n",
    )
    .unwrap();
    let mut up = Command::new(BIN)
        .arg("--run-dir")
        .arg(&run)
        .args(["up", "--profile"])
        .arg(&profile)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let socket = artemis_operator::socket_path(&run);
    let t0 = Instant::now();
    while !socket.exists() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    let modes = [mode(&run), mode(&run.join("logs")), mode(&socket)];
    let down = Command::new(BIN)
        .arg("--run-dir")
        .arg(&run)
        .arg("down")
        .output()
        .unwrap();
    let _ = up.wait();
    assert!(down.status.success());
    assert_eq!(modes, [0o700, 0o700, 0o600], "run folder, logs, socket");
    let _ = std::fs::remove_dir_all(&base);
}
