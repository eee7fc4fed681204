//! Harness for integration tests that start the real process binaries.
//!
//! Each [`Stack`] runs on its own iceoryx2 prefix, so tests can run in parallel. Binaries are
//! taken from the target folder the test itself was built into (`cargo build --bins` first;
//! `tools/test.sh` does). Processes run from the repository root so `config/` paths resolve.

pub mod crossing;
pub mod cycles;
pub mod faults;
pub mod foxglove_client;
pub mod hw_rig;
pub mod stepping;

use std::mem::ManuallyDrop;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig, Subscriber};
use artemis_msgs::{
    AppliedMode, ControllerStatus, JointState, OperatorCommand, SafetyState, SafetyStatus,
    SimGroundTruth,
};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `config/safety.toml` with its liveness limits widened, written into `dir`; returns its path.
/// For real-time tests on a shared 2-core machine, where a debug controller or a chain thread
/// can be descheduled for tens of ms without a fault (safety's real-time command wait trips at
/// `command_max_age_ticks` exactly). The flows under test are not the halt latency.
pub fn widened_safety(dir: &std::path::Path) -> PathBuf {
    let mut text = std::fs::read_to_string(repo_root().join("config/safety.toml")).unwrap();
    for (from, to) in [
        ("command_max_age_ticks = 5", "command_max_age_ticks = 60"),
        (
            "controller_heartbeat_max_age_ticks = 20",
            "controller_heartbeat_max_age_ticks = 100",
        ),
        (
            "joint_state_max_age_ms = 20.0",
            "joint_state_max_age_ms = 100.0",
        ),
        ("imu_max_age_ticks = 10", "imu_max_age_ticks = 50"),
        // As the hardware rig's max_missed_cycles: a descheduled chain thread is not a silent
        // actuator.
        ("no_reply_max_ticks = 10", "no_reply_max_ticks = 200"),
    ] {
        // A setting renamed or retuned in config/safety.toml must not leave it unwidened.
        assert!(text.contains(from), "config/safety.toml has no {from:?}");
        text = text.replace(from, to);
    }
    // A real-time overlay (in force where safety gets SCHED_FIFO, as root here) would need
    // widening too.
    assert!(
        !text.contains("\n[realtime"),
        "config/safety.toml has a [realtime] table: widen it here"
    );
    let path = dir.join("safety.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `config/launch/<name>.toml` with this build's binaries instead of `target/release` and each
/// `(from, to)` of `edits` replaced (every `from` must occur, so a changed profile fails here
/// rather than running unedited), written into `dir`; returns its path.
pub fn launch_profile(name: &str, dir: &std::path::Path, edits: &[(&str, &str)]) -> PathBuf {
    let path = repo_root().join(format!("config/launch/{name}.toml"));
    let mut text = std::fs::read_to_string(&path).unwrap();
    let bins = binary("artemis").parent().unwrap().display().to_string();
    for (from, to) in [("target/release", bins.as_str())].iter().chain(edits) {
        assert!(text.contains(from), "{} has no {from:?}", path.display());
        text = text.replace(from, to);
    }
    let out = dir.join(format!("{name}.toml"));
    std::fs::write(&out, text).unwrap();
    out
}

/// `artemis-replay LOG --tol 0` from the repository root; fails the test unless every logged
/// command is reproduced bit for bit (`MATCH`). Returns the report.
pub fn assert_replays(log: &std::path::Path) -> String {
    let out = Command::new(binary("artemis-replay"))
        .arg(log)
        .args(["--tol", "0"])
        .current_dir(repo_root())
        .output()
        .expect("artemis-replay");
    let report = String::from_utf8_lossy(&out.stdout).into_owned();
    eprintln!("{report}");
    assert!(
        out.status.success() && report.contains("MATCH"),
        "{} does not replay:\n{report}{}",
        log.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    report
}

/// Path of a workspace binary in the target folder this test (or `artemis-fault-matrix`) was
/// built into.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test exe path");
    // A test: target/<profile>/deps/<test>; a binary: target/<profile>/<bin>. Either way
    // target/<profile>/<name>.
    let mut dir = exe.parent().expect("target profile dir");
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir = dir.parent().expect("target profile dir");
    }
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} not built: run `cargo build --workspace --bins` first",
        path.display()
    );
    path
}

/// Everything a test saw on the bus.
#[derive(Default)]
pub struct Record {
    /// Ground truth samples in arrival order.
    pub truth: Vec<SimGroundTruth>,
    /// Safety statuses.
    pub safety: Vec<SafetyStatus>,
    /// Controller statuses.
    pub controller: Vec<ControllerStatus>,
    /// Joint states (only after [`Stack::record_joints`]).
    pub joints: Vec<JointState>,
}

impl Record {
    /// The first safety status in HALT_DAMPING (the trip), if any.
    pub fn first_trip(&self) -> Option<&SafetyStatus> {
        self.safety
            .iter()
            .find(|st| st.state() == Ok(SafetyState::HaltDamping))
    }

    /// The sim applied `mode` on every tick after `from`, and there was at least one (ground
    /// truth of tick k reports the mode applied on k − 1).
    pub fn applied_after(&self, from: u64, mode: AppliedMode) -> bool {
        let mut after = self.truth.iter().filter(|t| t.header.seq > from + 1);
        let mut any = false;
        after.all(|t| {
            any = true;
            t.applied_mode() == Ok(mode)
        }) && any
    }

    /// The first ground-truth tick after `from` on which the sim applied `mode`.
    pub fn first_applied(&self, from: u64, mode: AppliedMode) -> Option<u64> {
        self.truth
            .iter()
            .find(|t| t.header.seq > from && t.applied_mode() == Ok(mode))
            .map(|t| t.header.seq)
    }
}

/// A process of the stack under test.
pub struct Proc {
    /// Name (sim, safety, controller).
    pub name: String,
    /// The child.
    pub child: Child,
}

/// A running process set on a private bus prefix, with the test's own subscribers.
pub struct Stack {
    /// iceoryx2 prefix shared by every process of this stack.
    pub prefix: String,
    /// Processes by start order.
    pub procs: Vec<Proc>,
    /// The test's node. It and its ports are dropped by hand, ports first, before the bus's
    /// leftovers are removed ([`Drop`]).
    pub bus: ManuallyDrop<Bus>,
    /// Ground truth from the sim.
    pub truth: ManuallyDrop<Subscriber<SimGroundTruth>>,
    /// Safety status.
    pub safety: ManuallyDrop<Subscriber<SafetyStatus>>,
    /// Controller status.
    pub controller: ManuallyDrop<Subscriber<ControllerStatus>>,
    /// Joint states, once a test asks for them ([`Stack::record_joints`]).
    pub joints: Option<Subscriber<JointState>>,
    /// Process logs; removed when the stack drops, kept (and named on stderr) if the test failed.
    log_dir: Option<tempfile::TempDir>,
}

impl Stack {
    /// A new, empty stack on a unique prefix.
    pub fn new(tag: &str) -> Stack {
        Stack::open(tag, false)
    }

    /// [`Stack::new`] whose subscribers have the logger's deep queues
    /// ([`Bus::open_recorder`]): nothing is lost while the harness is busy elsewhere for a
    /// few hundred lockstep ticks.
    pub fn new_recording(tag: &str) -> Stack {
        Stack::open(tag, true)
    }

    fn open(tag: &str, recorder: bool) -> Stack {
        let config = BusConfig::unique_for_test(tag);
        let prefix = config.prefix.clone();
        let name = format!("test-{tag}");
        let bus = if recorder {
            Bus::open_recorder(&name, &config)
        } else {
            Bus::open(&name, &config)
        }
        .expect("test node");
        let truth = bus.subscriber::<SimGroundTruth>().expect("truth sub");
        let safety = bus.subscriber::<SafetyStatus>().expect("safety sub");
        let controller = bus
            .subscriber::<ControllerStatus>()
            .expect("controller sub");
        let log_dir = tempfile::Builder::new()
            .prefix(&format!("artemis-it-{tag}-"))
            .tempdir()
            .expect("scratch dir");
        Stack {
            prefix,
            procs: Vec::new(),
            bus: ManuallyDrop::new(bus),
            truth: ManuallyDrop::new(truth),
            safety: ManuallyDrop::new(safety),
            controller: ManuallyDrop::new(controller),
            joints: None,
            log_dir: Some(log_dir),
        }
    }

    /// Also record joint states in [`Stack::run_until`] (kinematics on ground truth).
    pub fn record_joints(&mut self) {
        self.joints = Some(
            self.bus
                .subscriber::<JointState>()
                .expect("joint state sub"),
        );
    }

    /// Starts the supervisor (`artemis --run-dir RUN_DIR up --profile PROFILE UP_ARGS…`) as
    /// process "supervisor" on this stack's bus.
    pub fn spawn_supervisor(
        &mut self,
        run_dir: &std::path::Path,
        profile: &std::path::Path,
        up_args: &[&str],
    ) {
        let (run, profile) = (run_dir.display().to_string(), profile.display().to_string());
        let mut args = vec!["--run-dir", &run, "up", "--profile", &profile];
        args.extend_from_slice(up_args);
        self.spawn("supervisor", "artemis", &args);
    }

    /// Starts binary `bin` with `args` as process `name`; stderr and stdout go to a log file.
    pub fn spawn(&mut self, name: &str, bin: &str, args: &[&str]) {
        let log = std::fs::File::create(self.dir().join(format!("{name}.log"))).expect("log file");
        let child = Command::new(binary(bin))
            .args(args)
            .current_dir(repo_root())
            .env("ARTEMIS_IOX_PREFIX", &self.prefix)
            .stdin(Stdio::null())
            .stdout(log.try_clone().expect("log"))
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {bin}: {e}"));
        self.procs.push(Proc {
            name: name.into(),
            child,
        });
    }

    /// Starts the standard lockstep set: safety and controller, then the sim for `ticks`.
    pub fn start_lockstep(tag: &str, ticks: u64, sim_extra: &[&str]) -> Stack {
        Stack::start_lockstep_with(tag, ticks, &[], sim_extra)
    }

    /// [`Stack::start_lockstep`] with extra controller arguments (after `--lockstep`; in
    /// lockstep the controller waits for the plan of its own tick, so runs are deterministic).
    pub fn start_lockstep_with(
        tag: &str,
        ticks: u64,
        controller_extra: &[&str],
        sim_extra: &[&str],
    ) -> Stack {
        let mut s = Stack::new(tag);
        s.spawn_lockstep_with(ticks, controller_extra, sim_extra);
        s
    }

    /// The process named `name`.
    pub fn proc(&mut self, name: &str) -> &mut Proc {
        self.procs
            .iter_mut()
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("no process {name}"))
    }

    /// Sends `sig` to process `name`.
    pub fn signal(&mut self, name: &str, sig: Signal) {
        let pid = self.proc(name).child.id() as i32;
        kill(Pid::from_raw(pid), sig).expect("kill");
    }

    /// The stack's own folder (process logs; tests put their files here too).
    pub fn dir(&self) -> &std::path::Path {
        self.log_dir.as_ref().expect("dropped only in Drop").path()
    }

    /// Starts safety and the controller (with `controller_extra` after `--lockstep`), then
    /// the sim for `ticks`, all in lockstep.
    pub fn spawn_lockstep(&mut self, ticks: u64, controller_extra: &[&str]) {
        self.spawn_lockstep_with(ticks, controller_extra, &[]);
    }

    /// [`Stack::spawn_lockstep`] with extra sim arguments.
    pub fn spawn_lockstep_with(
        &mut self,
        ticks: u64,
        controller_extra: &[&str],
        sim_extra: &[&str],
    ) {
        self.spawn(
            "safety",
            "artemis-safety",
            &["--config", "config/safety.toml", "--lockstep"],
        );
        let mut ctl = vec!["--lockstep"];
        ctl.extend_from_slice(controller_extra);
        self.spawn("controller", "artemis-controller", &ctl);
        let ticks = ticks.to_string();
        let mut args = vec!["--lockstep", "--max-ticks", ticks.as_str()];
        args.extend_from_slice(sim_extra);
        self.spawn("sim", "artemis-sim", &args);
    }

    /// The contents of a process's log so far (for assertion messages).
    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir().join(format!("{name}.log"))).unwrap_or_default()
    }

    /// Drains ground truth, safety and controller status until `pred` holds for a ground-truth
    /// sample (its `header.seq` is the sim tick) or `timeout` passes. Every sample seen is
    /// recorded in `rec`. Returns the sample that satisfied `pred`.
    pub fn run_until(
        &mut self,
        timeout: Duration,
        rec: &mut Record,
        mut pred: impl FnMut(&SimGroundTruth) -> bool,
    ) -> Option<SimGroundTruth> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            self.drain_status(rec);
            while let Ok(Some(t)) = self.truth.receive() {
                rec.truth.push(t);
                if pred(&t) {
                    // After a stall the truth queue runs ahead of what was drained above:
                    // take the statuses up to this tick too (lockstep: the controller's and
                    // safety's answers to a tick are out before the next tick's truth).
                    self.drain_status(rec);
                    return Some(t);
                }
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        None
    }

    /// Records every safety and controller status (and joint state, if subscribed) that has
    /// arrived.
    fn drain_status(&mut self, rec: &mut Record) {
        while let Ok(Some(st)) = self.safety.receive() {
            rec.safety.push(st);
        }
        while let Ok(Some(c)) = self.controller.receive() {
            rec.controller.push(c);
        }
        if let Some(js) = self.joints.as_mut() {
            while let Ok(Some(j)) = js.receive() {
                rec.joints.push(j);
            }
        }
    }

    /// Starts the MCAP logger writing to `mcap` and waits (up to 60 s) until it has
    /// subscribed, so a stack spawned after it is logged from its first sample, as the
    /// `sim-logged` profile starts it. Err with the logger's log if it did not come up.
    pub fn spawn_logger(&mut self, mcap: &std::path::Path) -> Result<(), String> {
        let out = mcap.display().to_string();
        self.spawn("logger", "artemis-logger", &["--output", out.as_str()]);
        let t0 = Instant::now();
        while !self.log("logger").contains("services and /tf to") {
            if t0.elapsed() > Duration::from_secs(60) {
                return Err(format!("logger not ready: {}", self.log("logger")));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(())
    }

    /// Stops the logger with SIGTERM so its file is complete. Err with its log unless it
    /// exited with 0 within 60 s.
    pub fn stop_logger(&mut self) -> Result<(), String> {
        self.signal("logger", Signal::SIGTERM);
        match self.wait_exit("logger", Duration::from_secs(60)) {
            Some(0) => Ok(()),
            code => Err(format!(
                "the logger exited with {code:?}: {}",
                self.log("logger")
            )),
        }
    }

    /// Waits for process `name` to exit; returns its exit code (None on timeout or signal).
    pub fn wait_exit(&mut self, name: &str, timeout: Duration) -> Option<i32> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if let Ok(Some(st)) = self.proc(name).child.try_wait() {
                return st.code();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        for p in self.procs.iter_mut().rev() {
            let _ = kill(Pid::from_raw(p.child.id() as i32), Signal::SIGCONT);
            let _ = kill(Pid::from_raw(p.child.id() as i32), Signal::SIGTERM);
        }
        let end = Instant::now() + Duration::from_secs(3);
        for p in self.procs.iter_mut() {
            while Instant::now() < end {
                if let Ok(Some(_)) = p.child.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = p.child.kill();
            let _ = p.child.wait();
        }
        let config = self.bus.config().clone();
        let _ = artemis_bus::cleanup_dead_nodes(&config);
        self.joints = None;
        // SAFETY: each is dropped once, here, and never used again (Drop).
        unsafe {
            ManuallyDrop::drop(&mut self.truth);
            ManuallyDrop::drop(&mut self.safety);
            ManuallyDrop::drop(&mut self.controller);
            ManuallyDrop::drop(&mut self.bus);
        }
        // iceoryx2 keeps the bus's node counter in /dev/shm after the last node; the prefix is
        // this stack's own.
        let _ = artemis_bus::remove_empty_bus(&config);
        if std::thread::panicking()
            && let Some(d) = self.log_dir.take()
        {
            eprintln!("process logs kept in {}", d.keep().display());
        }
    }
}

/// An operator command kept alive while a lockstep run advances: published at once when a run
/// starts (the command may have changed) and then every [`OperatorStream::PERIOD_TICKS`] sim
/// ticks, 10 Hz of sim time as an operator station streams it. Tied to sim time rather than the
/// wall clock, a change reaches the controller within a tick or two of the tick the test asked
/// for it at, so a session's inputs do not move with the machine's speed and load.
pub struct OperatorStream {
    publisher: artemis_bus::Publisher<OperatorCommand>,
}

impl OperatorStream {
    /// Sim ticks between re-publications (10 Hz).
    pub const PERIOD_TICKS: u64 = 100;

    /// A publisher on the stack's bus.
    pub fn new(s: &Stack) -> OperatorStream {
        OperatorStream {
            publisher: s
                .bus
                .publisher::<OperatorCommand>()
                .expect("operator publisher"),
        }
    }

    /// Runs `s` until ground truth reaches `tick`, publishing `cmd` (new sequence number and
    /// stamp each time); fails the test with the sim's log if the sim stops first.
    pub fn run_to(
        &mut self,
        s: &mut Stack,
        rec: &mut Record,
        cmd: &mut OperatorCommand,
        tick: u64,
        timeout: Duration,
    ) {
        let publisher = &mut self.publisher;
        let mut next: Option<u64> = None;
        let done = s.run_until(timeout, rec, |t| {
            let now = t.header.seq;
            if next.is_none_or(|n| now >= n) {
                next = Some(now + Self::PERIOD_TICKS);
                cmd.header.seq += 1;
                cmd.header.stamp_ns = artemis_bus::monotonic_ns();
                let _ = publisher.publish(cmd);
            }
            now >= tick
        });
        assert!(done.is_some(), "sim did not reach {tick}: {}", s.log("sim"));
    }
}
