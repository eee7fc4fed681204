//! The `artemis up` daemon: starts a profile's processes in order, waits for each to be ready,
//! reaps and restarts them, serves the control socket, and stops everything on `down` or
//! SIGINT/SIGTERM.
//!
//! Every child runs in its own process group (so a `sh -c` wrapper and its children get the same
//! signal) with `PR_SET_PDEATHSIG = SIGTERM` (so they do not outlive a killed supervisor).
//! Children are reaped with `waitpid` (`Child::try_wait`) every loop: iceoryx2 counts a zombie as
//! alive, and a restarted publisher would then fail with `ExceedsMaxSupportedPublishers`. After
//! every reap the dead nodes' iceoryx2 resources are removed so that a restarted process reconnects.

use crate::link::Link;
use crate::policy::{Decision, ExitKind, RestartHistory};
use crate::profile::{ProcessSpec, Profile, Readiness};
use crate::protocol::{
    CommandOutcome, CommandReport, ProcessStatus, Request, Response, Setpoint, Status,
};
use crate::setpoint::{self, OperatorSetpoint};
use crate::simops;
use artemis_msgs::{ModeRequest, SimAction, SimCommand};
use nix::sys::signal::{Signal, killpg};
use nix::unistd::Pid;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub use artemis_operator::{SOCKET_NAME, socket_path};

static TERMINATE: AtomicBool = AtomicBool::new(false);

extern "C" fn on_terminate(_: i32) {
    TERMINATE.store(true, Ordering::SeqCst);
}

/// Errors that end `artemis up`.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// Run directory or socket problems.
    #[error("{0}")]
    Setup(String),
    /// A process did not come up.
    #[error("bring-up failed: {0}")]
    BringUp(String),
}

/// Options of `artemis up`.
#[derive(Debug, Clone)]
pub struct DaemonOptions {
    /// The launch profile.
    pub profile: Profile,
    /// Use each process's `lockstep_command`.
    pub lockstep: bool,
    /// Terrain scene handed to the processes with a `scene_option` (`up --scene`).
    pub scene: Option<String>,
    /// Directory for the socket and the logs.
    pub run_dir: PathBuf,
    /// Print live status lines to stdout.
    pub live_status: bool,
    /// Hand each process its profile `realtime` settings (real time only; `up --no-realtime`
    /// turns it off).
    pub realtime: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PState {
    Pending,
    Starting,
    Running,
    Paused,
    Stopping,
    Backoff,
    Exited,
    Failed,
}

impl PState {
    fn name(self) -> &'static str {
        match self {
            PState::Pending => "pending",
            PState::Starting => "starting",
            PState::Running => "running",
            PState::Paused => "paused",
            PState::Stopping => "stopping",
            PState::Backoff => "backoff",
            PState::Exited => "exited",
            PState::Failed => "failed",
        }
    }
}

struct Proc {
    spec: ProcessSpec,
    child: Option<Child>,
    state: PState,
    since: Instant,
    history: RestartHistory,
    operator_restarts: u32,
    starts: u32,
    /// The operator (or shutdown) stopped it: no automatic restart.
    stop_requested: bool,
    /// Start it again as soon as it has been reaped (operator restart).
    restart_requested: bool,
    stop_deadline: Option<Instant>,
    ready_deadline: Option<Instant>,
    ready_at: Option<Instant>,
    restart_at: Option<Instant>,
    spawned_at: Instant,
    log_path: PathBuf,
    log_offset: u64,
    last_exit: Option<String>,
    note: Option<String>,
}

enum Wait {
    /// Answer once the process has no child any more.
    Exit(usize),
    /// Answer once the process is running again (or gave up).
    Ready(usize),
    /// Answer once safety reports OK after the re-arm (or time out).
    Rearm { heartbeat_at_send: u64 },
    /// Answer once a controller status computed after the command was sent shows it in force
    /// (or refused), or at the deadline.
    Command(Box<CommandWait>),
    /// Answer once a ground truth sent after the command shows it carried out.
    Gantry {
        command: SimCommand,
        sent_at: Instant,
    },
    /// `artemis reset`, step by step.
    Reset(ResetWait),
    /// Answer once everything is down.
    Down,
}

/// Where an `artemis reset` is: the controller stops (so it never sees the jump), the sim
/// resets, the controller starts again with a fresh estimate.
struct ResetWait {
    controller: Option<usize>,
    phase: ResetPhase,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ResetPhase {
    /// Waiting for the controller to exit.
    Stopping,
    /// Reset sent at this instant when the sim had done `resets_before` resets.
    Resetting {
        sent_at: Instant,
        resets_before: u64,
    },
    /// The controller is starting.
    Starting,
}

struct CommandWait {
    /// What this command set.
    setpoint: Setpoint,
    /// When it was published.
    sent_at: Instant,
    /// Statuses from before tick `baseline + SETTLE_TICKS` are not judged (None: the first
    /// status that arrives after sending sets it).
    baseline: Option<u64>,
    /// The latest judgement of a settled status.
    last: Option<CommandReport>,
}

struct Pending {
    stream: UnixStream,
    wait: Wait,
    deadline: Instant,
}

/// The daemon state.
pub struct Daemon {
    opts: DaemonOptions,
    procs: Vec<Proc>,
    link: Box<dyn Link>,
    listener: UnixListener,
    socket_path: PathBuf,
    started: Instant,
    bringup_next: usize,
    bringup_done: bool,
    shutting_down: bool,
    pending: Vec<Pending>,
    last_print: Instant,
    last_printed: String,
    /// The operator set-point published at 10 Hz.
    operator: OperatorSetpoint,
    next_operator_at: Instant,
}

fn now_s(since: Instant) -> f64 {
    since.elapsed().as_secs_f64()
}

fn parse_signal(name: &str) -> Result<Signal, String> {
    let up = name.to_ascii_uppercase();
    let up = up.strip_prefix("SIG").unwrap_or(&up);
    match up {
        "KILL" => Ok(Signal::SIGKILL),
        "TERM" => Ok(Signal::SIGTERM),
        "INT" => Ok(Signal::SIGINT),
        "HUP" => Ok(Signal::SIGHUP),
        "STOP" => Ok(Signal::SIGSTOP),
        "CONT" => Ok(Signal::SIGCONT),
        _ => Err(format!(
            "unknown signal {name:?} (use KILL, TERM, INT, HUP, STOP or CONT)"
        )),
    }
}

/// A scene's name as the sim reports it: the file stem of a path, else the name itself.
pub fn scene_name(scene: &str) -> String {
    Path::new(scene)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| scene.to_owned())
}

impl Daemon {
    /// Prepares the run directory and the control socket. Fails if another daemon is live there.
    pub fn new(opts: DaemonOptions, link: Box<dyn Link>) -> Result<Daemon, DaemonError> {
        let setup = |what: &str, p: &Path, e: std::io::Error| {
            DaemonError::Setup(format!("{what} {}: {e}", p.display()))
        };
        let logs = opts.run_dir.join("logs");
        let created = [!opts.run_dir.exists(), !logs.exists()];
        std::fs::create_dir_all(&logs).map_err(|e| setup("cannot create", &logs, e))?;
        let socket_path = socket_path(&opts.run_dir);
        if socket_path.exists() {
            if UnixStream::connect(&socket_path).is_ok() {
                return Err(DaemonError::Setup(format!(
                    "a supervisor is already running on {} (use `artemis down` first, or another --run-dir)",
                    socket_path.display()
                )));
            }
            // Stale socket from a supervisor that died.
            let _ = std::fs::remove_file(&socket_path);
        }
        // Owner-only: whoever can reach the socket can stop processes and command the robot.
        // The folders created here (run directory, logs) are closed to others; a given one
        // (`--run-dir /tmp`) is left as it is, and the socket itself is owner-only either way.
        use std::os::unix::fs::PermissionsExt;
        let private = |p: &Path, mode: u32| {
            std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode))
                .map_err(|e| setup("cannot restrict the permissions of", p, e))
        };
        for (dir, new) in [&opts.run_dir, &logs].into_iter().zip(created) {
            if new {
                private(dir, 0o700)?;
            }
        }
        let listener =
            UnixListener::bind(&socket_path).map_err(|e| setup("cannot bind", &socket_path, e))?;
        private(&socket_path, 0o600)?;
        listener
            .set_nonblocking(true)
            .map_err(|e| setup("cannot configure", &socket_path, e))?;
        let now = Instant::now();
        let procs = opts
            .profile
            .processes
            .iter()
            .map(|spec| {
                let log_path = logs.join(format!("{}.log", spec.name));
                let _ = File::create(&log_path);
                Proc {
                    spec: spec.clone(),
                    child: None,
                    state: PState::Pending,
                    since: now,
                    history: RestartHistory::default(),
                    operator_restarts: 0,
                    starts: 0,
                    stop_requested: false,
                    restart_requested: false,
                    stop_deadline: None,
                    ready_deadline: None,
                    ready_at: None,
                    restart_at: None,
                    spawned_at: now,
                    log_path,
                    log_offset: 0,
                    last_exit: None,
                    note: None,
                }
            })
            .collect();
        Ok(Daemon {
            opts,
            procs,
            link,
            listener,
            socket_path,
            started: now,
            bringup_next: 0,
            bringup_done: false,
            shutting_down: false,
            pending: Vec::new(),
            last_print: now,
            last_printed: String::new(),
            operator: OperatorSetpoint::default(),
            next_operator_at: now,
        })
    }

    fn say(&self, msg: &str) {
        if self.opts.live_status {
            println!("[artemis {:7.2}s] {msg}", now_s(self.started));
        }
    }

    fn set_state(&mut self, i: usize, s: PState) {
        let p = &mut self.procs[i];
        if p.state != s {
            p.state = s;
            p.since = Instant::now();
        }
    }

    /// Runs until `down`, SIGINT or SIGTERM. Returns an error if bring-up failed.
    pub fn run(mut self) -> Result<(), DaemonError> {
        install_signal_handlers();
        self.say(&format!(
            "profile {:?}{}{}: {} processes; control socket {}",
            self.opts.profile.name,
            if self.opts.lockstep {
                " (lockstep)"
            } else {
                ""
            },
            self.opts
                .scene
                .as_deref()
                .map(|s| format!(", scene {}", scene_name(s)))
                .unwrap_or_default(),
            self.procs.len(),
            self.socket_path.display()
        ));
        let mut result = Ok(());
        loop {
            let now = Instant::now();
            if TERMINATE.swap(false, Ordering::SeqCst) && !self.shutting_down {
                self.say("termination signal: stopping all processes");
                self.shutting_down = true;
            }
            self.link.poll();
            if self.link.enabled() && now >= self.next_operator_at {
                let _ = self.publish_operator(false, now);
            }
            self.reap(now);
            self.escalate_stops(now);
            self.check_readiness(now);
            self.restart_due(now);
            if !self.shutting_down
                && !self.bringup_done
                && let Err(e) = self.advance_bringup(now)
            {
                self.say(&format!("bring-up failed: {e}"));
                result = Err(DaemonError::BringUp(e));
                self.shutting_down = true;
            }
            if self.shutting_down && self.advance_shutdown(now) {
                break;
            }
            self.accept_clients(now);
            self.serve_pending(now);
            self.print_status(now);
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Some(r) = self.link.cleanup_dead_nodes() {
            self.say(&r);
        }
        let status = self.status();
        let done = Response {
            ok: true,
            message: "all processes stopped".into(),
            status: Some(status),
            command: None,
        };
        for p in std::mem::take(&mut self.pending) {
            respond(p.stream, &done);
        }
        let _ = std::fs::remove_file(&self.socket_path);
        self.say("down");
        result
    }

    /// Publishes the operator set-point (with `rearm`) and restarts the 10 Hz period.
    fn publish_operator(&mut self, rearm: bool, now: Instant) -> Result<(), String> {
        self.next_operator_at = now + setpoint::PERIOD;
        match self.link.send_operator(&self.operator.message(rearm)) {
            Ok(seq) => {
                self.operator.published += 1;
                self.operator.seq = seq;
                if self.operator.error.take().is_some() {
                    self.say("operator command published again");
                }
                Ok(())
            }
            Err(e) => {
                if self.operator.error.as_deref() != Some(e.as_str()) {
                    self.say(&format!("cannot publish the operator command: {e}"));
                    self.operator.error = Some(e.clone());
                }
                Err(e)
            }
        }
    }

    fn spawn(&mut self, i: usize, now: Instant) -> Result<(), String> {
        let lockstep = self.opts.lockstep;
        let profile_env = self.opts.profile.env.clone();
        let workdir = self.opts.profile.workdir.clone();
        // Children that talk back to this daemon (artemis-bridge --allow-commands) find its socket.
        let run_dir =
            std::path::absolute(&self.opts.run_dir).unwrap_or_else(|_| self.opts.run_dir.clone());
        let p = &mut self.procs[i];
        let argv = p
            .spec
            .argv(lockstep, self.opts.scene.as_deref(), self.opts.realtime);
        let mut log = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&p.log_path)
            .map_err(|e| format!("cannot open log {}: {e}", p.log_path.display()))?;
        p.starts += 1;
        let _ = writeln!(
            log,
            "=== artemis: start #{} of {}: {:?} ===",
            p.starts, p.spec.name, argv
        );
        p.log_offset = log.metadata().map(|m| m.len()).unwrap_or(0);
        let err_log = log
            .try_clone()
            .map_err(|e| format!("cannot open log: {e}"))?;
        let mut cmd = Command::new(&argv[0]);
        cmd.args(&argv[1..])
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err_log)
            .envs(&profile_env)
            .envs(&p.spec.env)
            .env("ARTEMIS_PROCESS_NAME", &p.spec.name)
            .env("ARTEMIS_RUN_DIR", &run_dir)
            .process_group(0);
        if let Some(w) = &workdir {
            cmd.current_dir(w);
        }
        // SAFETY: prctl is async-signal-safe; no allocation between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                nix::sys::prctl::set_pdeathsig(Signal::SIGTERM).map_err(std::io::Error::from)
            });
        }
        let child = cmd
            .spawn()
            .map_err(|e| format!("cannot start {} ({:?}): {e}", p.spec.name, argv[0]))?;
        let pid = child.id();
        p.child = Some(child);
        p.spawned_at = now;
        p.stop_requested = false;
        p.stop_deadline = None;
        p.restart_at = None;
        p.ready_at = None;
        p.ready_deadline = p.spec.ready.timeout().map(|t| now + t);
        let ready = p.spec.ready.clone();
        let name = p.spec.name.clone();
        match ready {
            Readiness::None => self.set_state(i, PState::Running),
            Readiness::Delay { ms } => {
                self.procs[i].ready_at = Some(now + Duration::from_millis(ms));
                self.set_state(i, PState::Starting);
            }
            _ => self.set_state(i, PState::Starting),
        }
        self.say(&format!("started {name} (pid {pid})"));
        Ok(())
    }

    fn reap(&mut self, now: Instant) {
        for i in 0..self.procs.len() {
            let status = match self.procs[i].child.as_mut().map(|c| c.try_wait()) {
                Some(Ok(Some(s))) => s,
                Some(Ok(None)) | None => continue,
                Some(Err(e)) => {
                    self.say(&format!(
                        "waitpid on {} failed: {e}",
                        self.procs[i].spec.name
                    ));
                    continue;
                }
            };
            let exit = match (status.code(), status.signal()) {
                (Some(c), _) => ExitKind::Code(c),
                (None, Some(s)) => ExitKind::Signal(s),
                _ => ExitKind::Code(-1),
            };
            let p = &mut self.procs[i];
            let pid = p.child.take().map(|c| c.id()).unwrap_or(0);
            p.last_exit = Some(exit.to_string());
            p.stop_deadline = None;
            let name = p.spec.name.clone();
            self.say(&format!("{name} (pid {pid}) ended: {exit}"));
            if let Some(r) = self.link.cleanup_dead_nodes() {
                self.say(&r);
            }
            let p = &mut self.procs[i];
            if self.shutting_down {
                self.set_state(i, PState::Exited);
            } else if p.restart_requested {
                p.restart_requested = false;
                if let Err(e) = self.spawn(i, now) {
                    self.procs[i].note = Some(e.clone());
                    self.say(&e);
                    self.set_state(i, PState::Failed);
                }
            } else if !self.bringup_done {
                // Crashing during bring-up aborts `up` (handled in advance_bringup).
                self.set_state(i, PState::Exited);
            } else {
                let stopped = p.stop_requested;
                let spec = p.spec.restart;
                match p.history.decide(&spec, exit, stopped, now) {
                    Decision::Restart { delay, attempt } => {
                        p.restart_at = Some(now + delay);
                        self.say(&format!(
                            "{name}: restart {attempt}/{} in {} ms (policy {:?})",
                            spec.max_restarts,
                            delay.as_millis(),
                            spec.policy
                        ));
                        self.set_state(i, PState::Backoff);
                    }
                    Decision::Stay => self.set_state(i, PState::Exited),
                    Decision::GiveUp { restarts } => {
                        self.procs[i].note =
                            Some(format!("gave up after {restarts} restarts in the window"));
                        self.say(&format!("{name}: gave up after {restarts} restarts"));
                        self.set_state(i, PState::Failed);
                    }
                }
            }
        }
    }

    fn signal(&mut self, i: usize, sig: Signal) -> Result<(), String> {
        let p = &self.procs[i];
        let Some(child) = &p.child else {
            return Err(format!(
                "process {} is not running (state {})",
                p.spec.name,
                p.state.name()
            ));
        };
        let pid = Pid::from_raw(child.id() as i32);
        killpg(pid, sig).map_err(|e| format!("cannot send {sig} to {}: {e}", p.spec.name))
    }

    /// Sends the stop signal (then SIGCONT, in case it is paused) and arms the SIGKILL deadline.
    fn stop(&mut self, i: usize, sig: Signal, now: Instant) -> Result<(), String> {
        self.signal(i, sig)?;
        if sig != Signal::SIGKILL {
            let _ = self.signal(i, Signal::SIGCONT);
        }
        let p = &mut self.procs[i];
        p.stop_requested = true;
        p.stop_deadline = Some(now + p.spec.stop_timeout);
        self.set_state(i, PState::Stopping);
        Ok(())
    }

    fn escalate_stops(&mut self, now: Instant) {
        for i in 0..self.procs.len() {
            if let Some(d) = self.procs[i].stop_deadline
                && now >= d
                && self.procs[i].child.is_some()
            {
                self.say(&format!(
                    "{} did not stop in time: SIGKILL",
                    self.procs[i].spec.name
                ));
                let _ = self.signal(i, Signal::SIGKILL);
                self.procs[i].stop_deadline = None;
            }
        }
    }

    fn log_contains(p: &Proc, pattern: &str) -> bool {
        let Ok(mut f) = File::open(&p.log_path) else {
            return false;
        };
        if f.seek(SeekFrom::Start(p.log_offset)).is_err() {
            return false;
        }
        let mut s = String::new();
        let _ = f.take(4 << 20).read_to_string(&mut s);
        s.contains(pattern)
    }

    fn check_readiness(&mut self, now: Instant) {
        for i in 0..self.procs.len() {
            if self.procs[i].state != PState::Starting || self.procs[i].child.is_none() {
                continue;
            }
            let ready = match &self.procs[i].spec.ready {
                Readiness::None => true,
                Readiness::Delay { .. } => self.procs[i].ready_at.is_some_and(|t| now >= t),
                Readiness::Log { pattern, .. } => Self::log_contains(&self.procs[i], pattern),
                Readiness::Service { service, .. } => {
                    let s = service.clone();
                    let since = self.procs[i].spawned_at;
                    self.link.service_ready(&s, since)
                }
            };
            if ready {
                let name = self.procs[i].spec.name.clone();
                self.set_state(i, PState::Running);
                self.say(&format!("{name} ready"));
            } else if self.procs[i].ready_deadline.is_some_and(|d| now >= d) {
                let name = self.procs[i].spec.name.clone();
                let msg = format!(
                    "{name} not ready within its readiness timeout ({:?})",
                    self.procs[i].spec.ready
                );
                self.say(&msg);
                self.procs[i].note = Some(msg);
                self.procs[i].ready_deadline = None;
                // Treated as a failure: kill it and let the restart policy (or bring-up) decide.
                let _ = self.signal(i, Signal::SIGKILL);
            }
        }
    }

    fn restart_due(&mut self, now: Instant) {
        for i in 0..self.procs.len() {
            if self.procs[i].state == PState::Backoff
                && self.procs[i].restart_at.is_some_and(|t| now >= t)
                && !self.shutting_down
                && let Err(e) = self.spawn(i, now)
            {
                self.say(&e);
                self.procs[i].note = Some(e);
                self.set_state(i, PState::Failed);
            }
        }
    }

    fn advance_bringup(&mut self, now: Instant) -> Result<(), String> {
        for p in &self.procs[..self.bringup_next] {
            if matches!(p.state, PState::Exited | PState::Failed) {
                return Err(format!(
                    "{} {} before it was ready{}; log {}:\n{}",
                    p.spec.name,
                    p.last_exit.as_deref().unwrap_or("failed"),
                    p.note
                        .as_deref()
                        .map(|n| format!(" ({n})"))
                        .unwrap_or_default(),
                    p.log_path.display(),
                    log_tail(&p.log_path, 15)
                ));
            }
        }
        let prev_ready =
            self.bringup_next == 0 || self.procs[self.bringup_next - 1].state == PState::Running;
        if !prev_ready {
            return Ok(());
        }
        if self.bringup_next == self.procs.len() {
            self.bringup_done = true;
            self.say("all processes ready");
            return Ok(());
        }
        let i = self.bringup_next;
        self.bringup_next += 1;
        self.spawn(i, now)
    }

    /// Stops processes in reverse start order, one at a time. True when all are down.
    fn advance_shutdown(&mut self, now: Instant) -> bool {
        for p in self.procs.iter_mut() {
            if p.state == PState::Backoff || p.state == PState::Pending {
                p.state = PState::Exited;
            }
        }
        let Some(i) = (0..self.procs.len())
            .rev()
            .find(|&i| self.procs[i].child.is_some())
        else {
            return true;
        };
        if self.procs[i].state != PState::Stopping || self.procs[i].restart_requested {
            self.procs[i].restart_requested = false;
            let sig = parse_signal(&self.procs[i].spec.stop_signal).unwrap_or(Signal::SIGTERM);
            let _ = self.stop(i, sig, now);
        }
        false
    }

    /// The status snapshot, with each process's real-time state read from /proc.
    pub fn status(&self) -> Status {
        self.snapshot(true)
    }

    /// `observe_rt = false` for the live status line (every loop): no /proc reads.
    fn snapshot(&self, observe_rt: bool) -> Status {
        Status {
            profile: self.opts.profile.name.clone(),
            lockstep: self.opts.lockstep,
            scene: self.opts.scene.as_deref().map(scene_name),
            supervisor_pid: std::process::id(),
            uptime_s: now_s(self.started),
            processes: self
                .procs
                .iter()
                .map(|p| ProcessStatus {
                    name: p.spec.name.clone(),
                    pid: p.child.as_ref().map(|c| c.id()),
                    state: p.state.name().into(),
                    restarts: p.history.total(),
                    operator_restarts: p.operator_restarts,
                    state_age_s: now_s(p.since),
                    last_exit: p.last_exit.clone(),
                    log: p.log_path.display().to_string(),
                    realtime: p
                        .child
                        .as_ref()
                        .filter(|_| observe_rt)
                        .and_then(|c| artemis_rt::observe(c.id()).ok())
                        .map(|o| o.summary()),
                })
                .collect(),
            safety: self.link.safety(),
            robot: self.link.robot(),
            operator: self.link.enabled().then(|| self.operator.info()),
            sim: self.link.sim_truth().map(|(gt, _)| simops::info(&gt)),
        }
    }

    /// The profile's sim process, or why the sim-only command `what` is refused.
    fn sim_process(&self, what: &str) -> Result<usize, String> {
        if !self.link.enabled() {
            return Err(crate::link::DISABLED.into());
        }
        self.opts
            .profile
            .process(simops::SIM_PROCESS)
            .map(|(i, _)| i)
            .map_err(|_| simops::no_sim(what, &self.opts.profile.name))
    }

    /// `artemis gantry on|off|height H`.
    fn gantry(&mut self, stream: UnixStream, action: &str, height: Option<f64>, now: Instant) {
        if let Err(e) = self.sim_process("gantry") {
            return respond(stream, &self.error(e));
        }
        let c = match simops::gantry_command(action, height) {
            Ok(c) => c,
            Err(e) => return respond(stream, &self.error(e)),
        };
        match self.link.send_sim(&c) {
            Ok(_) => {
                self.say(&format!(
                    "gantry {action}{}",
                    height.map(|h| format!(" {h} m")).unwrap_or_default()
                ));
                self.pending.push(Pending {
                    stream,
                    wait: Wait::Gantry {
                        command: c,
                        sent_at: now,
                    },
                    deadline: now + Duration::from_millis(1500),
                });
            }
            Err(e) => respond(stream, &self.error(format!("cannot send to the sim: {e}"))),
        }
    }

    /// `artemis reset`: stop the controller, reset the sim, start the controller.
    fn reset(&mut self, stream: UnixStream, now: Instant) {
        if let Err(e) = self.sim_process("reset") {
            return respond(stream, &self.error(e));
        }
        if !self.bringup_done {
            return respond(stream, &self.error("bring-up is still in progress".into()));
        }
        let controller = self
            .opts
            .profile
            .process(simops::CONTROLLER_PROCESS)
            .ok()
            .map(|(i, _)| i);
        let mut timeout = Duration::from_secs(10);
        if let Some(i) = controller {
            let p = &self.procs[i];
            timeout += p.spec.stop_timeout + p.spec.ready.timeout().unwrap_or(Duration::ZERO);
            if p.child.is_some() {
                let sig = parse_signal(&p.spec.stop_signal).unwrap_or(Signal::SIGTERM);
                if let Err(e) = self.stop(i, sig, now) {
                    return respond(stream, &self.error(e));
                }
            }
        }
        self.say("reset: stopping the controller, then resetting the sim");
        self.pending.push(Pending {
            stream,
            wait: Wait::Reset(ResetWait {
                controller,
                phase: ResetPhase::Stopping,
            }),
            deadline: now + timeout,
        });
    }

    /// One step of a [`Wait::Reset`]: the answer, once there is one.
    fn reset_progress(
        &mut self,
        w: &mut ResetWait,
        now: Instant,
        timed_out: bool,
    ) -> Option<Response> {
        if w.phase == ResetPhase::Stopping
            && w.controller.is_none_or(|i| self.procs[i].child.is_none())
        {
            let resets_before = self.link.sim_truth().map_or(0, |(gt, _)| gt.resets);
            if let Err(e) = self.link.send_sim(&SimCommand::new(SimAction::Reset)) {
                return Some(self.error(format!("cannot send the reset to the sim: {e}")));
            }
            w.phase = ResetPhase::Resetting {
                sent_at: now,
                resets_before,
            };
        }
        if let ResetPhase::Resetting {
            sent_at,
            resets_before,
        } = w.phase
            && self
                .link
                .sim_truth()
                .is_some_and(|(gt, at)| at > sent_at && gt.resets > resets_before)
        {
            self.say("reset: the sim is back at its start keyframe (held)");
            match w.controller {
                Some(i) => {
                    if let Err(e) = self.spawn(i, now) {
                        return Some(self.error(format!("reset done, but {e}")));
                    }
                    w.phase = ResetPhase::Starting;
                }
                None => return Some(self.ok("reset: robot back at the start keyframe, held until a command after a re-arm".into())),
            }
        }
        if w.phase == ResetPhase::Starting
            && let Some(i) = w.controller
        {
            let q = &self.procs[i];
            match q.state {
                PState::Running => {
                    return Some(self.ok(
                        "reset: robot back at the start keyframe, held; controller restarted (PASSIVE). Next: `artemis rearm` to stand".into(),
                    ));
                }
                PState::Exited | PState::Failed | PState::Backoff => {
                    return Some(self.error(format!(
                        "reset done, but the controller did not come back: {}; log {}",
                        q.last_exit.as_deref().unwrap_or("?"),
                        q.log_path.display()
                    )));
                }
                _ => {}
            }
        }
        timed_out.then(|| {
            self.error(match w.phase {
                ResetPhase::Stopping => "reset: the controller did not stop in time".into(),
                ResetPhase::Resetting { .. } => {
                    "reset sent, but the sim did not confirm it (is the sim running?)".into()
                }
                ResetPhase::Starting => "reset done, but the controller is not ready yet".into(),
            })
        })
    }

    fn accept_clients(&mut self, now: Instant) {
        loop {
            let stream = match self.listener.accept() {
                Ok((s, _)) => s,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return,
                Err(_) => return,
            };
            let _ = stream.set_nonblocking(false);
            let _ = stream.set_read_timeout(Some(Duration::from_millis(500)));
            let _ = stream.set_write_timeout(Some(Duration::from_millis(500)));
            let mut line = String::new();
            let read = stream
                .try_clone()
                .map(|s| BufReader::new(s).read_line(&mut line));
            let req = match read {
                Ok(Ok(_)) => serde_json::from_str::<Request>(line.trim())
                    .map_err(|e| format!("bad request {:?}: {e}", line.trim())),
                Ok(Err(e)) | Err(e) => Err(format!("cannot read request: {e}")),
            };
            match req {
                Ok(r) => self.handle(stream, r, now),
                Err(e) => respond(stream, &self.error(e)),
            }
        }
    }

    fn error(&self, message: String) -> Response {
        Response {
            ok: false,
            message,
            status: Some(self.status()),
            command: None,
        }
    }

    fn ok(&self, message: String) -> Response {
        Response {
            ok: true,
            message,
            status: Some(self.status()),
            command: None,
        }
    }

    fn handle(&mut self, stream: UnixStream, req: Request, now: Instant) {
        if self.shutting_down && !matches!(req, Request::Status | Request::Down) {
            return respond(
                stream,
                &self.error("the supervisor is shutting down".into()),
            );
        }
        match req {
            Request::Status => respond(stream, &self.ok("status".into())),
            Request::Down => {
                self.say("down requested");
                self.shutting_down = true;
                self.pending.push(Pending {
                    stream,
                    wait: Wait::Down,
                    deadline: now + Duration::from_secs(3600),
                });
            }
            Request::Kill { process, signal } => {
                let r = self.kill(&process, &signal, now);
                match r {
                    Ok(Some(i)) => self.pending.push(Pending {
                        stream,
                        wait: Wait::Exit(i),
                        deadline: now + self.procs[i].spec.stop_timeout + Duration::from_secs(5),
                    }),
                    Ok(None) => {
                        let msg = format!(
                            "sent SIG{} to {process}",
                            signal.to_ascii_uppercase().trim_start_matches("SIG")
                        );
                        respond(stream, &self.ok(msg))
                    }
                    Err(e) => respond(stream, &self.error(e)),
                }
            }
            Request::Restart { process } => match self.restart(&process, now) {
                Ok(i) => {
                    let p = &self.procs[i];
                    let d = p.spec.stop_timeout
                        + p.spec.ready.timeout().unwrap_or(Duration::ZERO)
                        + Duration::from_secs(10);
                    self.pending.push(Pending {
                        stream,
                        wait: Wait::Ready(i),
                        deadline: now + d,
                    });
                }
                Err(e) => respond(stream, &self.error(e)),
            },
            Request::Rearm { mode } => {
                let hb = self.link.safety().map(|s| s.heartbeat).unwrap_or(0);
                let level = match mode.as_str() {
                    "stand" => Some(ModeRequest::Stand),
                    "passive" => Some(ModeRequest::Passive),
                    "none" => None,
                    other => {
                        let e = format!("unknown mode {other:?} (stand, passive or none)");
                        return respond(stream, &self.error(e));
                    }
                };
                if !self.link.enabled() {
                    return respond(stream, &self.error(crate::link::DISABLED.into()));
                }
                // Refused while the robot lies on the floor (sim ground truth), whatever the mode:
                // a restarted controller's auto_stand (or a re-arm's stand request) would start
                // STAND from there once safety is OK.
                if let Some((gt, _)) = self.link.sim_truth()
                    && let Some(why) = simops::down_reason(&gt)
                {
                    self.say(&why);
                    return respond(stream, &self.error(why));
                }
                // The re-arm's mode request becomes the operator's mode level; `none` keeps it.
                if let Some(m) = level {
                    self.operator.set_mode(m);
                }
                // One sample carries rearm = 1; the 10 Hz samples after it carry 0.
                match self.publish_operator(true, now) {
                    Ok(()) => {
                        self.say(&format!("operator re-arm sent (mode request {mode})"));
                        self.pending.push(Pending {
                            stream,
                            wait: Wait::Rearm {
                                heartbeat_at_send: hb,
                            },
                            deadline: now + Duration::from_millis(1500),
                        })
                    }
                    Err(e) => respond(stream, &self.error(e)),
                }
            }
            Request::Command { setpoint } => self.command(stream, setpoint, now),
            Request::Gantry { action, height } => self.gantry(stream, &action, height, now),
            Request::Reset => self.reset(stream, now),
        }
    }

    /// `artemis command`: update the set-point, publish it at once, then wait for the controller.
    fn command(&mut self, stream: UnixStream, sp: Setpoint, now: Instant) {
        let mode = match setpoint::validate(&sp) {
            Ok(m) => m,
            Err(e) => return respond(stream, &self.error(format!("bad command: {e}"))),
        };
        if !self.link.enabled() {
            return respond(stream, &self.error(crate::link::DISABLED.into()));
        }
        self.operator.apply(&sp, mode);
        if let Err(e) = self.publish_operator(false, now) {
            let e = format!("cannot publish the operator command: {e}");
            return respond(stream, &self.error(e));
        }
        self.say(&format!(
            "operator command: {}",
            serde_json::to_string(&sp).unwrap_or_default()
        ));
        self.pending.push(Pending {
            stream,
            wait: Wait::Command(Box::new(CommandWait {
                setpoint: sp,
                sent_at: now,
                baseline: self.link.controller_status().map(|(s, _)| s.tick),
                last: None,
            })),
            deadline: now + Duration::from_millis(1500),
        });
    }

    /// One step of a [`Wait::Command`]: the answer, once there is one.
    fn command_progress(&self, w: &mut CommandWait, timed_out: bool) -> Option<Response> {
        let CommandWait {
            setpoint: sp,
            sent_at,
            baseline,
            last,
        } = w;
        let sent_at = *sent_at;
        if let Some((s, at)) = self.link.controller_status()
            && at > sent_at
        {
            let b = *baseline.get_or_insert(s.tick);
            if s.tick < b {
                // The tick counter went back (the sim or hardware restarted): count from here.
                *baseline = Some(s.tick);
            } else if s.tick >= b + setpoint::SETTLE_TICKS {
                *last = Some(setpoint::judge(sp, &s));
            }
        }
        let decided = last
            .as_ref()
            .is_some_and(|r| r.outcome != CommandOutcome::Unconfirmed);
        if !decided && !timed_out {
            return None;
        }
        let report = last.clone().unwrap_or_else(|| setpoint::no_answer(sp));
        let state = report.state.clone().unwrap_or_default();
        let message = match report.outcome {
            CommandOutcome::Accepted if report.clamped.is_empty() => {
                format!("controller took the command up (state {state})")
            }
            CommandOutcome::Accepted => format!(
                "controller took the command up with clamped fields: {} (state {state})",
                report
                    .clamped
                    .iter()
                    .map(|c| c.field.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            CommandOutcome::Refused => format!(
                "controller refused mode {} (state {state})",
                report.refused_mode.as_deref().unwrap_or("?")
            ),
            CommandOutcome::Unconfirmed => format!(
                "controller did not take the command up within 1.5 s: not in force: {} (state {state})",
                report.pending.join(", ")
            ),
            CommandOutcome::NoAnswer => "no controller status on the bus within 1.5 s (is the controller running?); the set-point is published anyway".into(),
        };
        self.say(&format!("operator command: {message}"));
        Some(Response {
            ok: report.outcome == CommandOutcome::Accepted,
            message,
            status: Some(self.status()),
            command: Some(report),
        })
    }

    /// Sends a signal. `Ok(Some(i))` if the caller should wait for the exit.
    fn kill(&mut self, process: &str, signal: &str, now: Instant) -> Result<Option<usize>, String> {
        let (i, _) = self.opts.profile.process(process)?;
        let sig = parse_signal(signal)?;
        match sig {
            Signal::SIGSTOP => {
                self.signal(i, sig)?;
                self.set_state(i, PState::Paused);
                self.say(&format!("{process} paused (SIGSTOP)"));
                Ok(None)
            }
            Signal::SIGCONT => {
                self.signal(i, sig)?;
                if self.procs[i].state == PState::Paused {
                    self.set_state(i, PState::Running);
                }
                Ok(None)
            }
            _ => {
                self.stop(i, sig, now)?;
                self.say(&format!(
                    "{process}: sent {sig} (operator kill: no automatic restart)"
                ));
                Ok(Some(i))
            }
        }
    }

    fn restart(&mut self, process: &str, now: Instant) -> Result<usize, String> {
        let (i, _) = self.opts.profile.process(process)?;
        if !self.bringup_done {
            return Err("bring-up is still in progress".into());
        }
        let p = &mut self.procs[i];
        p.operator_restarts += 1;
        p.history.clear_window();
        p.note = None;
        if p.child.is_some() {
            p.restart_requested = true;
            let sig = parse_signal(&p.spec.stop_signal).unwrap_or(Signal::SIGTERM);
            self.stop(i, sig, now)?;
            self.procs[i].restart_requested = true;
        } else {
            self.spawn(i, now)?;
        }
        self.say(&format!("{process}: operator restart"));
        Ok(i)
    }

    fn serve_pending(&mut self, now: Instant) {
        let pending = std::mem::take(&mut self.pending);
        for mut p in pending {
            let timed_out = now >= p.deadline;
            let done = match &mut p.wait {
                Wait::Down => None,
                Wait::Exit(i) => {
                    let q = &self.procs[*i];
                    if q.child.is_none() {
                        Some(self.ok(format!(
                            "{} stopped: {}",
                            q.spec.name,
                            q.last_exit.as_deref().unwrap_or("?")
                        )))
                    } else if now >= p.deadline {
                        Some(self.error(format!("{} has not exited yet", q.spec.name)))
                    } else {
                        None
                    }
                }
                Wait::Ready(i) => {
                    let q = &self.procs[*i];
                    match q.state {
                        PState::Running if !q.restart_requested => Some(self.ok(format!(
                            "{} restarted (pid {})",
                            q.spec.name,
                            q.child.as_ref().map(|c| c.id()).unwrap_or(0)
                        ))),
                        PState::Exited | PState::Failed | PState::Backoff => {
                            Some(self.error(format!(
                            "{} did not come back: {}{}; log {}",
                            q.spec.name,
                            q.last_exit.as_deref().unwrap_or("?"),
                            q.note.as_deref().map(|n| format!(" ({n})")).unwrap_or_default(),
                            q.log_path.display()
                        )))
                        }
                        _ if now >= p.deadline => Some(self.error(format!(
                            "{} is not ready yet ({})",
                            q.spec.name,
                            q.state.name()
                        ))),
                        _ => None,
                    }
                }
                Wait::Rearm { heartbeat_at_send } => {
                    let s = self.link.safety();
                    let fresh = s.as_ref().filter(|s| s.heartbeat > *heartbeat_at_send + 2);
                    match fresh {
                        Some(s) if s.state == "OK" => Some(self.ok("re-armed: safety OK".into())),
                        _ if now >= p.deadline => Some(self.error(match s {
                            None => "re-arm sent, but no safety status on the bus".into(),
                            Some(s) if s.state == "unknown" => {
                                "re-arm sent, but no safety status on the bus (is the safety process running?)".into()
                            }
                            Some(s) if !s.alive => "re-arm sent, but the safety process is silent".into(),
                            Some(s) => simops::still_latched(
                                &s.state,
                                s.last_trip.as_ref(),
                                self.opts.profile.process(simops::SIM_PROCESS).is_ok(),
                            ),
                        })),
                        _ => None,
                    }
                }
                Wait::Command(w) => self.command_progress(w, timed_out),
                Wait::Gantry { command, sent_at } => {
                    match self.link.sim_truth() {
                        Some((gt, at)) if at > *sent_at && simops::gantry_done(command, &gt) => {
                            Some(self.ok(crate::client::format_sim(&simops::info(&gt))))
                        }
                        _ if timed_out => Some(self.error(
                            "the sim did not confirm the gantry command within 1.5 s (is the sim running?)".into(),
                        )),
                        _ => None,
                    }
                }
                Wait::Reset(w) => self.reset_progress(w, now, timed_out),
            };
            match done {
                Some(resp) => respond(p.stream, &resp),
                None => self.pending.push(p),
            }
        }
    }

    fn print_status(&mut self, now: Instant) {
        if !self.opts.live_status {
            return;
        }
        let s = self.snapshot(false);
        let line = status_line(&s);
        if line != self.last_printed
            || now.duration_since(self.last_print) >= Duration::from_secs(5)
        {
            println!("[artemis {:7.2}s] {line}", now_s(self.started));
            self.last_printed = line;
            self.last_print = now;
        }
    }
}

/// One-line status summary (no timing fields, so it changes only when something happens).
pub fn status_line(s: &Status) -> String {
    let mut out = String::new();
    for p in &s.processes {
        out += &format!("{}:{}", p.name, p.state);
        if let Some(pid) = p.pid {
            out += &format!("({pid})");
        }
        out += " ";
    }
    if let Some(r) = &s.robot {
        out += &format!("| controller {}", r.controller_state);
        if !r.controller_alive {
            out += " (silent)";
        }
        if let Some(sp) = &r.setpoint {
            if !sp.clamped.is_empty() {
                out += &format!(" clamped {}", sp.clamped.join(","));
            }
            if let Some(m) = &sp.refused_request {
                out += &format!(" refused {m}");
            }
        }
        out += " ";
    }
    if let Some(o) = &s.operator {
        out += &format!("| operator {}", crate::client::format_setpoint(&o.setpoint));
        if o.error.is_some() {
            out += " (not publishing)";
        }
        out += " ";
    }
    match &s.safety {
        None => out += "| safety: no bus link",
        Some(sf) => {
            out += &format!("| safety {}", sf.state);
            if !sf.alive {
                out += " (silent)";
            }
            if let Some(t) = sf.last_trip.as_ref().filter(|t| t.latched) {
                out += &format!(" — {}", t.reason);
            }
        }
    }
    out
}

fn log_tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let v: Vec<&str> = text.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

fn respond(mut stream: UnixStream, r: &Response) {
    if let Ok(mut s) = serde_json::to_string(r) {
        s.push('\n');
        let _ = stream.write_all(s.as_bytes());
    }
}

fn install_signal_handlers() {
    use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, sigaction};
    let act = SigAction::new(
        SigHandler::Handler(on_terminate),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        let _ = sigaction(Signal::SIGINT, &act);
        let _ = sigaction(Signal::SIGTERM, &act);
    }
}
