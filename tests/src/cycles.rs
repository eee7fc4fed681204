//! Kill/restart cycles of the controller through the supervisor (`tools/fault-matrix --cycles
//! N`, docs/RELIABILITY.md): the lockstep `sim` profile on the gantry; each cycle is `artemis
//! kill controller` (safety latches), `artemis restart controller` (PASSIVE, still latched),
//! `artemis rearm` (back to STAND). After each restart it counts dead iceoryx2 nodes, zombie
//! children of the supervisor and the bus's entries in /dev/shm; at each re-arm it measures the
//! step between the last command the sim applied before it and the first after it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use artemis_bus::Subscriber;
use artemis_msgs::{AppliedMode, FsmState, JOINT_NAMES, JointCommand, SafetyState, SimGroundTruth};

use crate::{Record, Stack, binary, repo_root};

/// One cycle's figures.
#[derive(Debug, Clone, Default)]
pub struct Cycle {
    /// Dead iceoryx2 nodes after the restart.
    pub dead_nodes: usize,
    /// Zombie children of the supervisor after the restart.
    pub zombies: usize,
    /// The bus's /dev/shm entries after the restart.
    pub shm: usize,
    /// max |Δτ| applied by the sim across the re-arm (N·m) and its joint.
    pub tau_step: (f64, usize),
    /// max |Δq_des| between the two commands applied across the re-arm (rad) and its joint.
    pub q_des_step: (f64, usize),
    /// max |q_des − q| of the first command applied after the re-arm (rad).
    pub q_des_error: f64,
    /// max |τ_ff| of the first command applied after the re-arm (N·m): STAND's gravity and
    /// contact compensation, which it does not ramp.
    pub tau_ff_first: f64,
    /// Wall time of the cycle, s.
    pub secs: f64,
    /// Why the first re-arm was refused, if it was (then `artemis reset` and a re-arm).
    pub refused: Option<String>,
}

/// What the cycles left.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Every cycle.
    pub cycles: Vec<Cycle>,
    /// The bus's /dev/shm entries with the set standing, before the first cycle.
    pub shm_before: usize,
    /// Dead nodes after `artemis down`.
    pub dead_after_down: usize,
    /// Alive nodes after `artemis down` other than this harness's own.
    pub alive_after_down: Vec<String>,
    /// The bus's /dev/shm entries after `artemis down` and this harness's node is gone.
    pub shm_after: Vec<String>,
}

/// The bus's entries in /dev/shm (iceoryx2 names them by the prefix).
pub fn shm_entries(prefix: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Zombie children of `ppid`.
pub fn zombies_of(ppid: u32) -> Vec<u32> {
    let mut z = vec![];
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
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

/// config/launch/sim.toml with the binaries of this build instead of target/release.
pub fn sim_profile(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(repo_root().join("config/launch/sim.toml")).unwrap();
    let bins = binary("artemis").parent().unwrap().display().to_string();
    let p = dir.join("sim-profile.toml");
    std::fs::write(&p, text.replace("target/release", &bins)).unwrap();
    p
}

/// [`sim_profile`] with the sim's lockstep wait raised to `wait_ms` (a tick waits that long for
/// a late controller or safety before it goes on: a loaded machine must not trip safety).
pub fn sim_profile_waiting(dir: &Path, wait_ms: u32) -> Result<PathBuf, String> {
    let p = sim_profile(dir);
    let text = std::fs::read_to_string(&p).map_err(|e| e.to_string())?;
    let from = "artemis-sim\", \"--lockstep\"]";
    if !text.contains(from) {
        return Err(format!(
            "config/launch/sim.toml: no {from:?} to add --wait-ms to"
        ));
    }
    let to = format!("artemis-sim\", \"--lockstep\", \"--wait-ms\", \"{wait_ms}\"]");
    std::fs::write(&p, text.replace(from, &to)).map_err(|e| e.to_string())?;
    Ok(p)
}

/// `artemis --run-dir DIR …`.
fn cli(run_dir: &Path, args: &[&str]) -> Result<Output, String> {
    Command::new(binary("artemis"))
        .arg("--run-dir")
        .arg(run_dir)
        .args(args)
        .output()
        .map_err(|e| format!("artemis {args:?}: {e}"))
}

fn ok(run_dir: &Path, args: &[&str]) -> Result<String, String> {
    let o = cli(run_dir, args)?;
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    if o.status.success() {
        Ok(out)
    } else {
        Err(format!(
            "artemis {args:?} failed: {out}{}",
            String::from_utf8_lossy(&o.stderr)
        ))
    }
}

/// Ticks standing (STAND or BALANCE, safety OK) before each kill.
const STANDING_TICKS: u64 = 2000;
/// Ticks in HALT_DAMPING between the kill and the re-arm (more go by while the controller
/// restarts: the sim runs on without it).
const HANGING_TICKS: u64 = 200;

fn standing(h: &Harness) -> bool {
    matches!(h.controller(), Some(FsmState::Stand | FsmState::Balance))
        && h.safety() == Some(SafetyState::Ok)
}

// Fields drop in order: the subscriber before the stack, whose drop removes the bus's
// leftovers only once no port of its node is left.
struct Harness {
    cmds: Subscriber<JointCommand>,
    s: Stack,
    rec: Record,
    commands: Vec<JointCommand>,
}

impl Harness {
    /// Drains the bus for `d`.
    fn pump(&mut self, d: Duration) {
        self.s.run_until(d, &mut self.rec, |_| false);
        while let Ok(Some(c)) = self.cmds.receive() {
            self.commands.push(c);
        }
    }

    fn safety(&self) -> Option<SafetyState> {
        self.rec.safety.last().and_then(|s| s.state().ok())
    }

    fn controller(&self) -> Option<FsmState> {
        self.rec.controller.last().and_then(|c| c.state().ok())
    }

    fn until(
        &mut self,
        secs: u64,
        what: &str,
        pred: impl Fn(&Harness) -> bool,
    ) -> Result<(), String> {
        let end = Instant::now() + Duration::from_secs(secs);
        while !pred(self) {
            if Instant::now() > end {
                return Err(format!(
                    "timed out waiting for {what} (safety {:?}, controller {:?})\nsupervisor log:\n{}",
                    self.safety(),
                    self.controller(),
                    self.s.log("supervisor")
                ));
            }
            self.pump(Duration::from_millis(5));
        }
        Ok(())
    }

    /// `artemis ARGS` while draining the bus (the CLI waits for answers; meanwhile the
    /// lockstep sim runs on and a subscriber's queue would overflow).
    fn ok(&mut self, run_dir: &Path, args: &[&str]) -> Result<String, String> {
        let (dir, a): (PathBuf, Vec<String>) =
            (run_dir.into(), args.iter().map(|s| s.to_string()).collect());
        let t = std::thread::spawn(move || {
            let a: Vec<&str> = a.iter().map(String::as_str).collect();
            ok(&dir, &a)
        });
        while !t.is_finished() {
            self.pump(Duration::from_millis(2));
        }
        t.join()
            .map_err(|_| "the CLI thread panicked".to_string())?
    }

    /// The newest sim tick seen.
    fn tick(&self) -> u64 {
        self.rec
            .truth
            .last()
            .map(|t| t.header.seq)
            .or(self.rec.safety.last().map(|s| s.tick))
            .unwrap_or(0)
    }

    /// Runs `ticks` sim ticks on, failing if `holds` stops holding (`what` names it).
    fn hold(
        &mut self,
        ticks: u64,
        what: &str,
        holds: impl Fn(&Harness) -> bool,
    ) -> Result<(), String> {
        let end = self.tick() + ticks;
        self.until(120, what, |h| h.tick() >= end || !holds(h))?;
        if holds(self) {
            Ok(())
        } else {
            Err(format!(
                "{what} did not hold on tick {} (safety {:?}: {}, controller {:?})",
                self.tick(),
                self.safety(),
                self.rec
                    .safety
                    .last()
                    .map(|s| s.reason())
                    .unwrap_or_default(),
                self.controller()
            ))
        }
    }

    /// Forgets what was recorded (keeps the newest status of each kind).
    fn clear(&mut self) {
        fn keep<T>(v: &mut Vec<T>) {
            if v.len() > 1 {
                v.drain(..v.len() - 1);
            }
        }
        keep(&mut self.rec.safety);
        keep(&mut self.rec.controller);
        self.rec.truth.clear();
        self.commands.clear();
    }
}

/// max |a − b| over the joints, with the joint.
fn max_step(a: &[f64], b: &[f64]) -> (f64, usize) {
    a.iter()
        .zip(b)
        .enumerate()
        .map(|(j, (x, y))| ((x - y).abs(), j))
        .fold((0.0, 0), |m, x| if x.0 > m.0 { x } else { m })
}

/// The re-arm steps of one cycle: the first ground-truth sample whose applied mode is
/// `Command` after one that is not (safety damping, or PASSIVE's zero torque for the tick
/// between safety's OK and STAND); truth of tick k reports the command of tick k − 1.
fn rearm_steps(
    truth: &[SimGroundTruth],
    cmds: &[JointCommand],
    c: &mut Cycle,
) -> Result<(), String> {
    let i = truth
        .windows(2)
        .position(|w| {
            w[0].applied_mode() != Ok(AppliedMode::Command)
                && w[1].applied_mode() == Ok(AppliedMode::Command)
        })
        .ok_or_else(|| {
            let mut modes: Vec<(u64, u8)> = vec![];
            for t in truth {
                if modes.last().is_none_or(|m| m.1 != t.applied_mode) {
                    modes.push((t.header.seq, t.applied_mode));
                }
            }
            format!("no switch to Command seen at the re-arm: modes from tick {modes:?}")
        })?;
    let (before, after) = (&truth[i], &truth[i + 1]);
    c.tau_step = max_step(&after.tau_applied, &before.tau_applied);
    let applied = after.header.seq - 1;
    let cmd = |seq: u64| cmds.iter().rev().find(|c| c.source_seq == seq);
    if let (Some(a), Some(b)) = (cmd(applied), cmd(applied - 1)) {
        c.q_des_step = max_step(&a.q_des, &b.q_des);
    }
    if let Some(a) = cmd(applied) {
        c.tau_ff_first = a.tau_ff.iter().fold(0.0, |m, x| m.max(x.abs()));
    }
    Ok(())
}

/// Runs `n` kill/restart/re-arm cycles; `progress` gets each cycle as it ends.
pub fn run(n: usize, mut progress: impl FnMut(usize, &Cycle)) -> Result<Report, String> {
    let s = Stack::new_recording("cycles");
    let cmds = s
        .bus
        .subscriber::<JointCommand>()
        .map_err(|e| e.to_string())?;
    let mut h = Harness {
        s,
        cmds,
        rec: Record::default(),
        commands: vec![],
    };
    h.s.record_joints();
    let run_dir = h.s.dir().join("run");
    std::fs::create_dir_all(&run_dir).map_err(|e| e.to_string())?;
    // 200 ms: a killed controller costs 3 waits once per cycle (max_consecutive_misses).
    let profile = sim_profile_waiting(&run_dir, 200)?.display().to_string();
    let run_dir_s = run_dir.display().to_string();
    h.s.spawn(
        "supervisor",
        "artemis",
        &[
            "--run-dir",
            &run_dir_s,
            "up",
            "--profile",
            &profile,
            "--lockstep",
            "--quiet",
        ],
    );
    h.until(180, "the robot standing", |h| {
        h.controller() == Some(FsmState::Stand) && h.safety() == Some(SafetyState::Ok)
    })?;
    // On the gantry, as a lab runs the robot: a re-arm from the floor is refused.
    h.ok(&run_dir, &["gantry", "on"])?;
    // The anchor 3 cm up: the rope carries about 150 N of the standing robot, so a damped
    // robot sinks a few cm, not onto its knees (legs folded into each other trip the re-arm's
    // self-collision check).
    h.ok(&run_dir, &["gantry", "height", "2.53"])?;
    h.hold(STANDING_TICKS, "standing before the first cycle", standing)?;
    h.clear();
    let sup = h.s.proc("supervisor").child.id();
    let mut report = Report {
        shm_before: shm_entries(&h.s.prefix).len(),
        ..Report::default()
    };
    let mut last_joints = None;
    for k in 0..n {
        let t0 = Instant::now();
        let mut c = Cycle::default();
        h.ok(&run_dir, &["kill", "controller"])?;
        h.until(60, "HALT_DAMPING after the kill", |h| {
            h.safety() == Some(SafetyState::HaltDamping)
        })?;
        // The robot hangs on the gantry, damped, for a while (an operator is not instant).
        h.hold(HANGING_TICKS, "HALT_DAMPING while killed", |h| {
            h.safety() == Some(SafetyState::HaltDamping)
        })?;
        h.ok(&run_dir, &["restart", "controller"])?;
        h.clear();
        h.until(60, "the new controller PASSIVE", |h| {
            h.rec.controller.len() > 50 && h.controller() == Some(FsmState::Passive)
        })?;
        if h.safety() != Some(SafetyState::HaltDamping) {
            return Err(format!("cycle {k}: the restart cleared the latch"));
        }
        let census = artemis_bus::node_census(h.s.bus.config()).map_err(|e| e.to_string())?;
        c.dead_nodes = census.dead.len();
        c.zombies = zombies_of(sup).len();
        c.shm = shm_entries(&h.s.prefix).len();
        h.clear();
        if let Err(e) = h.ok(&run_dir, &["rearm"]) {
            // Damped on the gantry the legs may fold into each other (safety then refuses the
            // re-arm, naming the links): the operator's way out is a reset, then the re-arm.
            if !e.contains("re-arm refused") {
                return Err(e);
            }
            c.refused = Some(e.lines().next().unwrap_or("").to_string());
            h.ok(&run_dir, &["reset"])?;
            h.clear();
            h.until(60, "the controller PASSIVE after the reset", |h| {
                h.rec.controller.len() > 50 && h.controller() == Some(FsmState::Passive)
            })?;
            h.clear();
            h.ok(&run_dir, &["rearm"])?;
        }
        h.until(60, "STAND after the re-arm", |h| {
            h.controller() == Some(FsmState::Stand)
                && h.safety() == Some(SafetyState::Ok)
                && h.rec
                    .truth
                    .last()
                    .is_some_and(|t| t.applied_mode() == Ok(AppliedMode::Command))
        })?;
        // A few ticks more, so the commands around the switch have all arrived.
        h.pump(Duration::from_millis(50));
        rearm_steps(&h.rec.truth, &h.commands, &mut c).map_err(|e| format!("cycle {k}: {e}"))?;
        if let Some(first) = h
            .rec
            .truth
            .iter()
            .find(|t| t.applied_mode() == Ok(AppliedMode::Command))
        {
            let applied = first.header.seq - 1;
            let js = h
                .rec
                .joints
                .iter()
                .find(|j| j.header.seq == applied)
                .or(last_joints.as_ref());
            if let (Some(js), Some(cmd)) = (js, h.commands.iter().find(|c| c.source_seq == applied))
            {
                c.q_des_error = max_step(&cmd.q_des, &js.q).0;
            }
        }
        last_joints = h.rec.joints.last().copied();
        h.rec.joints.clear();
        h.clear();
        // Standing again for a while before the next kill: the ramp has ended.
        h.hold(STANDING_TICKS, "standing after the re-arm", standing)?;
        c.secs = t0.elapsed().as_secs_f64();
        progress(k, &c);
        report.cycles.push(c);
        h.clear();
    }
    h.ok(&run_dir, &["down"])?;
    let t0 = Instant::now();
    while h
        .s
        .proc("supervisor")
        .child
        .try_wait()
        .ok()
        .flatten()
        .is_none()
    {
        if t0.elapsed() > Duration::from_secs(60) {
            return Err("the supervisor did not exit after down".into());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let census = artemis_bus::node_census(h.s.bus.config()).map_err(|e| e.to_string())?;
    report.dead_after_down = census.dead.len();
    report.alive_after_down = census
        .alive
        .into_iter()
        .filter(|n| !n.starts_with("test-cycles"))
        .collect();
    let prefix = h.s.prefix.clone();
    drop(h);
    report.shm_after = shm_entries(&prefix);
    Ok(report)
}

/// The report as Markdown (what docs/RELIABILITY.md holds).
pub fn summary(r: &Report) -> String {
    let n = r.cycles.len();
    let max = |f: fn(&Cycle) -> f64| r.cycles.iter().map(f).fold(0.0, f64::max);
    let worst = |f: fn(&Cycle) -> (f64, usize)| {
        r.cycles
            .iter()
            .map(f)
            .fold((0.0, 0), |m, x| if x.0 > m.0 { x } else { m })
    };
    let (tau, tj) = worst(|c| c.tau_step);
    let (qd, qj) = worst(|c| c.q_des_step);
    let mut tau_sorted: Vec<f64> = r.cycles.iter().map(|c| c.tau_step.0).collect();
    tau_sorted.sort_by(f64::total_cmp);
    let median = tau_sorted.get(n / 2).copied().unwrap_or(0.0);
    let shm: Vec<usize> = r.cycles.iter().map(|c| c.shm).collect();
    format!(
        "| figure | value |\n|---|---|\n\
         | cycles | {n} |\n\
         | dead iceoryx2 nodes after a restart (max) | {} |\n\
         | zombie children of the supervisor after a restart (max) | {} |\n\
         | bus entries in /dev/shm: standing before the cycles / after each restart (min–max) | {} / {}–{} |\n\
         | dead / other alive nodes after `artemis down` | {} / {} |\n\
         | bus entries in /dev/shm once every node is gone | {} {:?} |\n\
         | applied torque step at the re-arm, max (joint) / median | {tau:.3} N·m ({}) / {median:.3} N·m |\n\
         | q_des step between the commands across the re-arm, max (joint) | {qd:.4} rad ({}) |\n\
         | first q_des after the re-arm vs measured q, max | {:.4} rad |\n\
         | \\|τ_ff\\| of the first command after the re-arm, max | {:.3} N·m |\n\
         | re-arms refused (links in contact; then `artemis reset` and a re-arm) | {} |\n\
         | wall time per cycle, max | {:.1} s |\n",
        r.cycles.iter().map(|c| c.dead_nodes).max().unwrap_or(0),
        r.cycles.iter().map(|c| c.zombies).max().unwrap_or(0),
        r.shm_before,
        shm.iter().min().unwrap_or(&0),
        shm.iter().max().unwrap_or(&0),
        r.dead_after_down,
        r.alive_after_down.len(),
        r.shm_after.len(),
        r.shm_after,
        JOINT_NAMES[tj],
        JOINT_NAMES[qj],
        max(|c| c.q_des_error),
        max(|c| c.tau_ff_first),
        r.cycles.iter().filter(|c| c.refused.is_some()).count(),
        max(|c| c.secs),
    )
}

/// What is wrong with the report: a dead node, a zombie, a growing or leftover /dev/shm, or a
/// re-arm step above `max_tau_step` N·m.
pub fn problems(r: &Report, max_tau_step: f64) -> Vec<String> {
    let mut p = vec![];
    for (k, c) in r.cycles.iter().enumerate() {
        if c.dead_nodes > 0 {
            p.push(format!(
                "cycle {}: {} dead iceoryx2 nodes",
                k + 1,
                c.dead_nodes
            ));
        }
        if c.zombies > 0 {
            p.push(format!("cycle {}: {} zombies", k + 1, c.zombies));
        }
        if c.shm > r.shm_before {
            p.push(format!(
                "cycle {}: {} /dev/shm entries, {} before",
                k + 1,
                c.shm,
                r.shm_before
            ));
        }
        if c.tau_step.0 > max_tau_step {
            p.push(format!(
                "cycle {}: torque step {:.3} N·m on {} at the re-arm (bound {max_tau_step})",
                k + 1,
                c.tau_step.0,
                JOINT_NAMES[c.tau_step.1]
            ));
        }
    }
    if r.dead_after_down > 0 || !r.alive_after_down.is_empty() {
        p.push(format!(
            "after down: {} dead nodes, alive {:?}",
            r.dead_after_down, r.alive_after_down
        ));
    }
    if !r.shm_after.is_empty() {
        p.push(format!(
            "after down: /dev/shm entries left {:?}",
            r.shm_after
        ));
    }
    p
}
