//! The teleop against a running supervisor: `artemis up --lockstep --scene boxes` brings the
//! real process set up on the boxes scene, and `artemis-teleop --keyboard` reads a scripted key
//! sequence from a pipe. What it sets is checked where an operator would look: `artemis status
//! --json` (the set-point the supervisor publishes and the one the controller has in force).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

use artemis_bus::BusConfig;
use artemis_integration::{binary, repo_root};
use artemis_operator::protocol::Status;

struct Up {
    dir: PathBuf,
    child: Child,
}

impl Up {
    fn start(tag: &str, args: &[&str]) -> Up {
        let dir = std::env::temp_dir().join(format!("artemis-it-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = BusConfig::unique_for_test(tag);
        // config/launch/sim.toml with the binaries of this build instead of target/release.
        let text = std::fs::read_to_string(repo_root().join("config/launch/sim.toml")).unwrap();
        let bins = binary("artemis").parent().unwrap().display().to_string();
        let profile = dir.join("sim-test.toml");
        std::fs::write(&profile, text.replace("target/release", &bins)).unwrap();
        let child = Command::new(binary("artemis"))
            .arg("--run-dir")
            .arg(&dir)
            .args(["up", "--profile"])
            .arg(&profile)
            .args(args)
            .current_dir(repo_root())
            .env("ARTEMIS_IOX_PREFIX", &cfg.prefix)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(dir.join("up.out")).unwrap())
            .stderr(std::fs::File::create(dir.join("up.err")).unwrap())
            .spawn()
            .unwrap();
        Up { dir, child }
    }

    fn file(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(name)).unwrap_or_default()
    }

    fn status(&self) -> Option<Status> {
        let o = Command::new(binary("artemis"))
            .arg("--run-dir")
            .arg(&self.dir)
            .args(["status", "--json"])
            .output()
            .unwrap();
        serde_json::from_slice(&o.stdout).ok()
    }

    fn wait_for(&self, what: &str, timeout: Duration, f: impl Fn(&Status) -> bool) -> Status {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.status()
                && f(&s)
            {
                return s;
            }
            assert!(
                t0.elapsed() < timeout,
                "timed out waiting for {what}; status {:?}\n{}{}",
                self.status(),
                self.file("up.out"),
                self.file("up.err")
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Up {
    fn drop(&mut self) {
        let _ = Command::new(binary("artemis"))
            .arg("--run-dir")
            .arg(&self.dir)
            .arg("down")
            .output();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(20) {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

fn teleop(dir: &Path) -> (Child, ChildStdin) {
    let mut child = Command::new(binary("artemis-teleop"))
        .args(["--keyboard", "--run-dir"])
        .arg(dir)
        .current_dir(repo_root())
        .stdin(Stdio::piped())
        .stdout(std::fs::File::create(dir.join("teleop.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("teleop.err")).unwrap())
        .spawn()
        .unwrap();
    let stdin = child.stdin.take().unwrap();
    (child, stdin)
}

fn near(a: Option<f64>, b: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() < 1e-9)
}

#[test]
fn scripted_keys_drive_the_set_point_through_the_supervisor_on_the_boxes_scene() {
    let up = Up::start("teleop", &["--lockstep", "--scene", "boxes", "--quiet"]);
    let s = up.wait_for("the stack standing", Duration::from_secs(120), |s| {
        s.robot
            .as_ref()
            .is_some_and(|r| ["Stand", "Balance"].contains(&r.controller_state.as_str()))
    });
    // `up --scene` reached the sim.
    assert_eq!(s.scene.as_deref(), Some("boxes"));
    let sim_log = up.file("logs/sim.log");
    assert!(sim_log.contains("scene boxes ("), "{sim_log}");
    assert!(sim_log.contains("--scene"), "{sim_log}");

    let (mut child, mut keys) = teleop(&up.dir);
    let out = || up.file("teleop.out") + &up.file("teleop.err");
    keys.write_all(b"wwwaqr").unwrap();
    let s = up.wait_for("the first keys", Duration::from_secs(30), |s| {
        let op = &s.operator.as_ref().unwrap().setpoint;
        near(op.vx, 0.3) && near(op.vy, 0.05) && near(op.yaw_rate, 0.1) && op.com_height.is_some()
    });
    // The controller has them in force too.
    let in_force = up.wait_for("the keys in force", Duration::from_secs(30), |s| {
        s.robot
            .as_ref()
            .and_then(|r| r.setpoint.as_ref())
            .is_some_and(|sp| {
                (sp.velocity[0] - 0.3).abs() < 1e-9 && (sp.velocity[2] - 0.1).abs() < 1e-9
            })
    });
    let h = s.operator.as_ref().unwrap().setpoint.com_height.unwrap();
    assert!((0.70..=0.86).contains(&h), "height {h}: {}", out());
    assert!(in_force.robot.unwrap().setpoint.unwrap().clamped.is_empty());

    // Out of range: 25 more presses stop at the vx limit (2.1 m/s) and say so.
    keys.write_all("w".repeat(25).as_bytes()).unwrap();
    up.wait_for("vx at its limit", Duration::from_secs(30), |s| {
        near(s.operator.as_ref().unwrap().setpoint.vx, 2.1)
    });
    assert!(
        out().contains("clamped: vx 2.2 is out of range [-2.1, 2.1]: clamped to 2.1"),
        "{}",
        out()
    );
    // Velocities to zero (space), then RUN (key 4): the controller goes through WALK to RUN
    // and runs in place.
    keys.write_all(b" 4").unwrap();
    up.wait_for("RUN in force", Duration::from_secs(60), |s| {
        s.robot
            .as_ref()
            .is_some_and(|r| r.controller_state == "Run")
    });
    // Quit: the velocities go to zero on the way out.
    keys.write_all(b"x").unwrap();
    let t0 = Instant::now();
    let code = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st.code();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "teleop did not quit: {}",
            out()
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(code, Some(0), "{}", out());
    let s = up.status().unwrap();
    let op = &s.operator.as_ref().unwrap().setpoint;
    assert!(
        near(op.vx, 0.0) && near(op.vy, 0.0) && near(op.yaw_rate, 0.0),
        "{op:?}"
    );
    let text = out();
    assert!(
        text.contains("w / s   vx"),
        "the mapping is printed at start: {text}"
    );
    // The safety process never tripped.
    let safety = s.safety.unwrap();
    assert_eq!(safety.state, "OK", "{safety:?}");
}

#[test]
fn teleop_without_a_supervisor_and_with_bad_arguments() {
    let dir = std::env::temp_dir().join(format!("artemis-it-nosup-{}", std::process::id()));
    let o = Command::new(binary("artemis-teleop"))
        .args(["--keyboard", "--run-dir"])
        .arg(&dir)
        .current_dir(repo_root())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no supervisor is running"));
    let o = Command::new(binary("artemis-teleop"))
        .args(["--timeout-ms", "soon"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--timeout-ms"));
    let o = Command::new(binary("artemis-teleop"))
        .arg("--help")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("--keyboard"));
    // Options in any order.
    let o = Command::new(binary("artemis-teleop"))
        .arg("--run-dir")
        .arg(&dir)
        .args(["--timeout-ms", "100", "--keyboard"])
        .current_dir(repo_root())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
