//! The shipped rehearsal profile (`config/launch/hardware-emulated.toml`, docs/HARDWARE.md): the
//! supervisor starts both BEAR chain emulators and the CV7 emulator, then the hardware process
//! set on them with the shipped configs (`--set` pointing the ports at the emulators); the
//! controller stands the emulated robot with safety OK, and `artemis down` stops everything.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use artemis_integration::{Record, Stack, binary, launch_profile, widened_safety};
use artemis_msgs::{FsmState, SafetyState};

const PROCESSES: [&str; 7] = [
    "lower-emulator",
    "upper-emulator",
    "imu-emulator",
    "hardware",
    "imu",
    "safety",
    "controller",
];

/// The profile with this build's binaries, private emulator links, safety's liveness limits
/// widened (real time on a shared machine, debug builds), and, as `up --no-realtime` leaves the
/// hardware process its hw.toml `[realtime]`, that off too.
fn profile(dir: &Path) -> PathBuf {
    let max_missed = r#""--set", "defence.max_missed_cycles=200","#;
    let no_rt = format!(
        r#"{max_missed} "--set", "realtime.priority=0", "--set", "realtime.lock_memory=false","#
    );
    let emu = format!("{}/emu-", dir.display());
    let safety = widened_safety(dir).display().to_string();
    launch_profile(
        "hardware-emulated",
        dir,
        &[
            (max_missed, no_rt.as_str()),
            ("/tmp/artemis-emu-", emu.as_str()),
            ("config/safety.toml", safety.as_str()),
        ],
    )
}

fn cli(run_dir: &Path, args: &[&str]) -> Output {
    Command::new(binary("artemis"))
        .arg("--run-dir")
        .arg(run_dir)
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_rehearsal_profile_stands_the_emulated_robot_under_safety() {
    let mut s = Stack::new("rehearsal");
    let run_dir = s.dir().join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    let profile = profile(s.dir());
    s.spawn_supervisor(&run_dir, &profile, &["--no-realtime"]);
    let mut rec = Record::default();
    let end = Instant::now() + Duration::from_secs(120);
    let standing = |r: &Record| {
        r.controller.last().and_then(|c| c.state().ok()) == Some(FsmState::Stand)
            && r.safety.last().and_then(|c| c.state().ok()) == Some(SafetyState::Ok)
    };
    while !standing(&rec) {
        assert!(
            Instant::now() < end,
            "not standing: controller {:?}, safety {:?}\n{}",
            rec.controller.last().map(|c| c.state()),
            rec.safety.last().map(|c| c.reason()),
            s.log("supervisor")
        );
        s.run_until(Duration::from_millis(20), &mut rec, |_| false);
    }
    // Two more seconds standing: no trip, every process still running.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(2) {
        s.run_until(Duration::from_millis(20), &mut rec, |_| false);
    }
    assert!(standing(&rec), "{}", s.log("supervisor"));
    let trip = rec.first_trip();
    assert!(trip.is_none(), "tripped: {}", trip.unwrap().reason());
    let status = String::from_utf8_lossy(&cli(&run_dir, &["status"]).stdout).into_owned();
    for name in PROCESSES {
        let line = status
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no {name} in status:\n{status}"));
        assert!(line.contains("running"), "{line}\n{status}");
    }
    let down = cli(&run_dir, &["down"]);
    assert!(
        down.status.success(),
        "{}",
        String::from_utf8_lossy(&down.stderr)
    );
    assert_eq!(
        s.wait_exit("supervisor", Duration::from_secs(20)),
        Some(0),
        "{}",
        s.log("supervisor")
    );
}
