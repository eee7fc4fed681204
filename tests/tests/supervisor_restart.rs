//! The supervisor (`artemis`) driving the real lockstep stack (docs/SUPERVISOR.md): kill the controller, see
//! safety latch; restart it through the supervisor, see it reconnect and stay PASSIVE with safety
//! still latched; re-arm, see it STAND again (on the gantry). Then 20 kill/restart cycles leave no dead iceoryx2
//! node, no zombie and no stale shared memory.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use artemis_integration::{Record, Stack, binary, launch_profile};
use artemis_msgs::{FsmState, SafetyState};

struct Sup<'a> {
    run_dir: &'a Path,
}

impl Sup<'_> {
    fn cli(&self, args: &[&str]) -> Output {
        Command::new(binary("artemis"))
            .arg("--run-dir")
            .arg(self.run_dir)
            .args(args)
            .output()
            .unwrap()
    }
    fn ok(&self, args: &[&str]) -> String {
        let o = self.cli(args);
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            o.status.success(),
            "artemis {args:?} failed: {out}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        out
    }
    /// (pid, state) of `name` from the `artemis status` table.
    fn proc(&self, name: &str) -> (Option<u64>, String) {
        let out = self.ok(&["status"]);
        let line = out
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no {name} in status:\n{out}"));
        let f: Vec<&str> = line.split_whitespace().collect();
        (f[1].parse().ok(), f[2].to_string())
    }
    fn pid(&self, name: &str) -> Option<u64> {
        self.proc(name).0
    }
}

/// Runs the stack until `pred` holds on the record (fails after `secs`).
fn until(s: &mut Stack, rec: &mut Record, secs: u64, what: &str, pred: impl Fn(&Record) -> bool) {
    let end = Instant::now() + Duration::from_secs(secs);
    while !pred(rec) {
        assert!(Instant::now() < end, "timed out waiting for {what}");
        rec.truth.clear();
        s.run_until(Duration::from_millis(20), rec, |_| false);
    }
}

fn controller_state(rec: &Record) -> Option<FsmState> {
    rec.controller.last().and_then(|c| c.state().ok())
}

fn safety_state(rec: &Record) -> Option<SafetyState> {
    rec.safety.last().and_then(|c| c.state().ok())
}

fn zombies_of(ppid: u32) -> Vec<u32> {
    let mut z = vec![];
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        let Some((_, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let f: Vec<&str> = rest.split_whitespace().collect();
        if f.len() > 1 && f[0] == "Z" && f[1] == ppid.to_string() {
            z.push(e.file_name().to_string_lossy().parse().unwrap_or(0));
        }
    }
    z
}

#[test]
fn controller_restart_through_the_supervisor_stays_passive_until_rearm_and_cycles_leave_nothing_behind()
 {
    let mut s = Stack::new("sup");
    let run_dir = s.dir().join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    // config/launch/sim.toml with the binaries of this build.
    let profile = launch_profile("sim", &run_dir, &[]);
    s.spawn_supervisor(&run_dir, &profile, &["--lockstep"]);
    let sup = Sup { run_dir: &run_dir };
    let mut rec = Record::default();

    until(&mut s, &mut rec, 120, "the robot standing", |r| {
        controller_state(r) == Some(FsmState::Stand) && safety_state(r) == Some(SafetyState::Ok)
    });
    for name in ["sim", "safety", "controller"] {
        assert_eq!(sup.proc(name).1, "running");
    }
    let (sim_pid, safety_pid) = (sup.pid("sim"), sup.pid("safety"));
    // On the gantry, as a lab runs the robot: without it the damped robot is on the floor by
    // the time the new controller is up, and a re-arm from there is refused (crash_recovery.rs).
    sup.ok(&["gantry", "on"]);

    // Kill: safety latches; the supervisor does not restart an operator kill.
    sup.ok(&["kill", "controller"]);
    until(&mut s, &mut rec, 60, "HALT_DAMPING", |r| {
        safety_state(r) == Some(SafetyState::HaltDamping)
    });
    let trip = *rec
        .safety
        .iter()
        .find(|st| st.state() == Ok(SafetyState::HaltDamping))
        .unwrap();
    assert_eq!(trip.check, 2, "command_stale expected: {}", trip.reason());
    assert!(
        trip.trip_tick - trip.last_valid_command_seq <= 3,
        "{}",
        trip.reason()
    );
    let status = sup.ok(&["status"]);
    assert!(
        status.contains("command_stale") && status.contains("ticks after the last valid command"),
        "{status}"
    );
    assert_eq!(
        sup.proc("controller").1,
        "exited",
        "an operator kill must not be undone"
    );

    // Restart: it reconnects (readiness = its status is seen on the bus), starts PASSIVE, and
    // safety stays latched: nothing moves until the operator re-arms.
    sup.ok(&["restart", "controller"]);
    rec.controller.clear();
    until(&mut s, &mut rec, 60, "the new controller's status", |r| {
        r.controller.len() > 200
    });
    assert_eq!(
        controller_state(&rec),
        Some(FsmState::Passive),
        "{}",
        s.log("supervisor")
    );
    assert_eq!(safety_state(&rec), Some(SafetyState::HaltDamping));
    let status = sup.ok(&["status"]);
    assert!(
        status.contains("controller: Passive") && status.contains("safety: HALT_DAMPING"),
        "{status}"
    );
    assert_eq!(
        sup.pid("sim"),
        sim_pid,
        "restarting the controller touched the sim"
    );
    assert_eq!(
        sup.pid("safety"),
        safety_pid,
        "restarting the controller touched safety"
    );

    // Re-arm: safety OK, controller back to STAND.
    sup.ok(&["rearm"]);
    until(&mut s, &mut rec, 60, "STAND after re-arm", |r| {
        controller_state(r) == Some(FsmState::Stand) && safety_state(r) == Some(SafetyState::Ok)
    });

    // 20 kill/restart cycles: every restart reconnects, no dead node, no zombie.
    let sup_pid = s.proc("supervisor").child.id();
    for cycle in 0..20 {
        sup.ok(&["kill", "controller"]);
        sup.ok(&["restart", "controller"]);
        let census = artemis_bus::node_census(s.bus.config()).unwrap();
        assert!(
            census.dead.is_empty(),
            "cycle {cycle}: dead nodes {census:?}"
        );
        assert!(zombies_of(sup_pid).is_empty(), "cycle {cycle}: zombies");
    }
    assert_eq!(sup.pid("sim"), sim_pid);
    sup.ok(&["down"]);
    assert_eq!(
        s.wait_exit("supervisor", Duration::from_secs(30)),
        Some(0),
        "{}",
        s.log("supervisor")
    );
    let census = artemis_bus::node_census(s.bus.config()).unwrap();
    assert!(census.dead.is_empty(), "{census:?}");
    assert_eq!(
        census.alive.len(),
        1,
        "only the test's own node may be left: {census:?}"
    );
}
