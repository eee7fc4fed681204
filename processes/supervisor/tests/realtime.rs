//! A profile's `realtime` settings reach a real ARTEMIS process (artemis-safety) as its
//! `--rt-*` options; without the privileges it says so in exactly one warning naming each
//! refused setting and how to grant it, runs on, and `artemis status` shows what the kernel
//! really runs it with. The privileges are taken away from the supervisor (and so from its
//! children) whoever runs the test: CAP_SYS_NICE and CAP_IPC_LOCK leave the bounding set
//! (root), the rtprio limit is 0 and the memlock limit 64 KiB (anyone). So no thread of the
//! test ever runs under SCHED_FIFO, for root and other users alike.

use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

mod common;
use common::{BIN, Sup};

const REPO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// A binary of this build beside `artemis` (tools/test.sh builds every binary first).
fn sibling(name: &str) -> PathBuf {
    let p = std::path::Path::new(BIN).with_file_name(name);
    assert!(
        p.exists(),
        "{} missing: build it first (cargo build --bins)",
        p.display()
    );
    p
}

/// `artemis up` without real-time privileges.
fn up_unprivileged(name: &str, profile: &str) -> Sup {
    let dir = std::env::temp_dir().join(format!("artemis-sup-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("profile.toml");
    std::fs::write(&path, profile).unwrap();
    let mut cmd = Command::new(BIN);
    cmd.arg("--run-dir")
        .arg(&dir)
        .args(["up", "--profile"])
        .arg(&path)
        .stdout(Stdio::from(
            std::fs::File::create(dir.join("up.out")).unwrap(),
        ))
        .stderr(Stdio::from(
            std::fs::File::create(dir.join("up.err")).unwrap(),
        ));
    // SAFETY: only syscalls between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            use nix::sys::resource::{Resource, setrlimit};
            // Not permitted for a non-root user, who lacks both capabilities anyway.
            const CAP_IPC_LOCK: nix::libc::c_ulong = 14;
            const CAP_SYS_NICE: nix::libc::c_ulong = 23;
            for cap in [CAP_IPC_LOCK, CAP_SYS_NICE] {
                let _ = nix::libc::prctl(nix::libc::PR_CAPBSET_DROP, cap, 0, 0, 0);
            }
            setrlimit(Resource::RLIMIT_RTPRIO, 0, 0)?;
            setrlimit(Resource::RLIMIT_MEMLOCK, 64 << 10, 64 << 10)?;
            Ok(())
        });
    }
    Sup {
        dir,
        child: cmd.spawn().unwrap(),
    }
}

#[test]
fn refused_realtime_settings_give_one_warning_and_status_shows_what_runs() {
    let prefix = format!("rt{}_", std::process::id());
    let profile = format!(
        r#"
workdir = "{REPO}"
[env]
ARTEMIS_IOX_PREFIX = "{prefix}"
[bus]
enabled = false
[[process]]
name = "safety"
command = ["{safety}", "--config", "config/safety.toml"]
ready = {{ kind = "log", pattern = "real-time", timeout_ms = 20000 }}
realtime = {{ priority = 10, lock_memory = true, cpus = [0] }}
stop_timeout_ms = 2000
"#,
        safety = sibling("artemis-safety").display()
    );
    let sup = up_unprivileged("rt-fallback", &profile);
    let s = sup.wait_for("safety running", Duration::from_secs(30), |s| {
        Sup::state(s, "safety") == "running"
    });
    let log = std::fs::read_to_string(&s.processes[0].log).unwrap();
    // The supervisor handed the settings over as the shared options.
    assert!(
        log.contains(r#""--rt-priority", "10", "--rt-lock-memory", "--rt-cpus", "0""#),
        "{log}"
    );
    let warnings: Vec<&str> = log.lines().filter(|l| l.contains("warning")).collect();
    assert_eq!(warnings.len(), 1, "exactly one warning: {log}");
    let w = warnings[0];
    for needle in [
        "artemis-safety: warning: real-time settings not applied",
        "SCHED_FIFO 10 (checks)",
        "CAP_SYS_NICE",
        "mlockall",
        "CAP_IPC_LOCK",
        "memlock",
    ] {
        assert!(w.contains(needle), "{needle:?} missing: {w}");
    }
    // What was permitted was applied, and said so.
    assert!(log.contains("artemis-safety: real-time: CPUs 0"), "{log}");
    let rt = s.processes[0].realtime.as_deref().unwrap_or_default();
    assert!(
        rt.starts_with("normal scheduling; not locked; CPUs 0"),
        "status: {rt:?}"
    );
    let text = sup.cli(&["status"]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("real-time safety: normal scheduling; not locked; CPUs 0"),
        "{text}"
    );
    assert!(sup.down().success());
}
