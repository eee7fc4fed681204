//! The supervisor binary in a private run folder, shared by the supervisor's integration tests.
#![allow(dead_code)] // each test crate uses a different part

use artemis_supervisor::protocol::Status;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_artemis");

/// A running `artemis up` with its run folder (kept when a test fails).
pub struct Sup {
    pub dir: PathBuf,
    pub child: Child,
}

impl Sup {
    pub fn up(name: &str, profile: &str, extra_env: &[(&str, &str)]) -> Sup {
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
        for (k, v) in extra_env {
            cmd.env(k, v);
        }
        let child = cmd.spawn().unwrap();
        Sup { dir, child }
    }

    pub fn cli(&self, args: &[&str]) -> Output {
        Command::new(BIN)
            .arg("--run-dir")
            .arg(&self.dir)
            .args(args)
            .output()
            .unwrap()
    }

    pub fn status(&self) -> Option<Status> {
        let o = self.cli(&["status", "--json"]);
        if !o.status.success() {
            return None;
        }
        serde_json::from_slice(&o.stdout).ok()
    }

    pub fn wait_for(&self, what: &str, timeout: Duration, f: impl Fn(&Status) -> bool) -> Status {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.status()
                && f(&s)
            {
                return s;
            }
            if t0.elapsed() > timeout {
                panic!(
                    "timed out waiting for {what}; last status {:?}\nup.out:\n{}",
                    self.status(),
                    std::fs::read_to_string(self.dir.join("up.out")).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn state<'a>(s: &'a Status, name: &str) -> &'a str {
        &s.processes.iter().find(|p| p.name == name).unwrap().state
    }

    pub fn pid(s: &Status, name: &str) -> Option<u32> {
        s.processes.iter().find(|p| p.name == name).unwrap().pid
    }

    /// The stdout and stderr of `up` so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("up.out")).unwrap_or_default()
            + &std::fs::read_to_string(self.dir.join("up.err")).unwrap_or_default()
    }

    pub fn down(mut self) -> std::process::ExitStatus {
        let o = self.cli(&["down"]);
        assert!(
            o.status.success(),
            "down failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                return st;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "supervisor did not exit"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Sup {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        // Keep the logs of a failed test for inspection.
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
