//! Launch profiles (`config/launch/<name>.toml`): which processes, in which order, how to tell
//! that each is ready, and how to restart it.
//!
//! ```toml
//! description = "MuJoCo simulation"
//! [env]                      # extra environment for every process
//! RUST_LOG = "info"
//! [bus]                      # the supervisor's own iceoryx2 link (safety status, re-arm, cleanup)
//! enabled = true
//! [[process]]                # started in file order, each after the previous one is ready
//! name = "sim"
//! command = ["target/release/artemis-sim", "--realtime"]
//! lockstep_command = ["target/release/artemis-sim", "--lockstep"]   # optional, for `up --lockstep`
//! scene_option = "--scene"   # optional: `up --scene X` appends `--scene X` to this process
//! ready = { kind = "log", pattern = "ready", timeout_ms = 20000 }   # none | delay | log | service
//! restart = { policy = "on-failure", max_restarts = 3, restart_delay_ms = 200,
//!             max_restart_delay_ms = 5000, restart_window_s = 60 }
//! stop_signal = "TERM"       # then SIGKILL after stop_timeout_ms
//! stop_timeout_ms = 3000
//! realtime = { priority = 80, lock_memory = true, cpus = [1], threads = { planner = 70 } }
//! ```
//! `realtime` (optional, `artemis_rt::RtSettings`) is handed to the process as the shared
//! `--rt-*` options in real time only: never with `up --lockstep` or `up --no-realtime`.
//! Restart vocabulary follows dora-rs: `never | on-failure | always`, exponential backoff from
//! `restart_delay_ms` up to `max_restart_delay_ms`, and at most `max_restarts` within
//! `restart_window_s` (0 = over the whole run).

use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Errors while loading a profile.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file could not be read.
    #[error("cannot read launch profile {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// Not valid TOML, a wrong type or an unknown key.
    #[error("launch profile {origin}: {message}")]
    Parse {
        /// File name.
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// Semantically invalid (duplicate names, empty command, …).
    #[error("launch profile {origin}: process {process:?}: {message}")]
    Invalid {
        /// File name.
        origin: String,
        /// Process name (or index).
        process: String,
        /// What is wrong.
        message: String,
    },
}

/// When a process that exited is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicyKind {
    /// Never.
    #[default]
    Never,
    /// When it exits with a non-zero status or is killed by a signal it did not get from the operator.
    OnFailure,
    /// Whenever it exits without the operator having stopped it.
    Always,
}

/// Restart policy of one process.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestartPolicy {
    /// Which exits trigger a restart.
    #[serde(default)]
    pub policy: RestartPolicyKind,
    /// Maximum automatic restarts within the window; then the process is `failed`.
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// Delay before the first restart, ms; doubles per restart in the window.
    #[serde(default = "default_restart_delay_ms")]
    pub restart_delay_ms: u64,
    /// Upper bound of the backoff, ms.
    #[serde(default = "default_max_restart_delay_ms")]
    pub max_restart_delay_ms: u64,
    /// Window in which restarts are counted, s (0 = whole run).
    #[serde(default)]
    pub restart_window_s: u64,
}

fn default_max_restarts() -> u32 {
    3
}
fn default_restart_delay_ms() -> u64 {
    200
}
fn default_max_restart_delay_ms() -> u64 {
    5000
}

impl Default for RestartPolicy {
    fn default() -> Self {
        RestartPolicy {
            policy: RestartPolicyKind::Never,
            max_restarts: default_max_restarts(),
            restart_delay_ms: default_restart_delay_ms(),
            max_restart_delay_ms: default_max_restart_delay_ms(),
            restart_window_s: 0,
        }
    }
}

/// How the supervisor decides that a started process is ready.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Readiness {
    /// Ready as soon as it is spawned.
    None,
    /// Ready after a fixed delay (if still alive).
    Delay {
        /// Delay, ms.
        ms: u64,
    },
    /// Ready when its stdout/stderr log contains `pattern`.
    Log {
        /// Substring to look for.
        pattern: String,
        /// Give up after this long, ms.
        #[serde(default = "default_ready_timeout_ms")]
        timeout_ms: u64,
    },
    /// Ready when a sample published after the process started arrives on `service` (one of
    /// `artemis/joint_state`, `artemis/imu`, `artemis/safety_status`, `artemis/joint_command`,
    /// `artemis/controller_status`; needs `[bus] enabled = true`).
    Service {
        /// Service name, e.g. `artemis/joint_state`.
        service: String,
        /// Give up after this long, ms.
        #[serde(default = "default_ready_timeout_ms")]
        timeout_ms: u64,
    },
}

fn default_ready_timeout_ms() -> u64 {
    20_000
}

impl Readiness {
    /// The readiness timeout, if the check has one.
    pub fn timeout(&self) -> Option<Duration> {
        match self {
            Readiness::Log { timeout_ms, .. } | Readiness::Service { timeout_ms, .. } => {
                Some(Duration::from_millis(*timeout_ms))
            }
            _ => None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProcess {
    name: String,
    command: Vec<String>,
    #[serde(default)]
    lockstep_command: Option<Vec<String>>,
    #[serde(default)]
    scene_option: Option<String>,
    #[serde(default)]
    ready: Option<Readiness>,
    #[serde(default)]
    restart: Option<RestartPolicy>,
    #[serde(default)]
    stop_signal: Option<String>,
    #[serde(default)]
    stop_timeout_ms: Option<u64>,
    #[serde(default)]
    env: BTreeMap<String, String>,
    #[serde(default)]
    realtime: Option<artemis_rt::RtSettings>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBus {
    #[serde(default = "yes")]
    enabled: bool,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    #[serde(default)]
    description: String,
    #[serde(default)]
    workdir: Option<PathBuf>,
    #[serde(default)]
    env: BTreeMap<String, String>,
    #[serde(default)]
    bus: Option<RawBus>,
    #[serde(default)]
    process: Vec<RawProcess>,
}

/// Services a `service` readiness check can watch.
pub const READY_SERVICES: [&str; 5] = [
    "artemis/joint_state",
    "artemis/imu",
    "artemis/safety_status",
    "artemis/joint_command",
    "artemis/controller_status",
];

/// Signals a profile may name for stopping a process.
pub const STOP_SIGNALS: [&str; 4] = ["TERM", "INT", "HUP", "KILL"];

/// One process of a profile.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessSpec {
    /// Unique name (`sim`, `controller`, `safety`, …), used on the command line.
    pub name: String,
    /// Program and arguments for real-time mode.
    pub command: Vec<String>,
    /// Program and arguments for `up --lockstep` (defaults to `command`).
    pub lockstep_command: Option<Vec<String>>,
    /// The option through which this process takes a terrain scene (`--scene`): `up --scene X`
    /// appends it and `X` to the command line.
    pub scene_option: Option<String>,
    /// Readiness check.
    pub ready: Readiness,
    /// Restart policy.
    pub restart: RestartPolicy,
    /// Signal name sent first on stop (`TERM`, `INT`, `HUP` or `KILL`).
    pub stop_signal: String,
    /// Time between the stop signal and SIGKILL.
    pub stop_timeout: Duration,
    /// Extra environment.
    pub env: BTreeMap<String, String>,
    /// Real-time settings, passed as `--rt-*` options in real time (not in lockstep).
    pub realtime: artemis_rt::RtSettings,
}

impl ProcessSpec {
    /// The command line for the given mode.
    pub fn command_for(&self, lockstep: bool) -> &[String] {
        match (&self.lockstep_command, lockstep) {
            (Some(c), true) => c,
            _ => &self.command,
        }
    }

    /// The command line for the given mode and terrain scene (`up --scene`), with the
    /// real-time options when `realtime` (real time, not `--no-realtime`).
    pub fn argv(&self, lockstep: bool, scene: Option<&str>, realtime: bool) -> Vec<String> {
        let mut argv = self.command_for(lockstep).to_vec();
        if let (Some(opt), Some(scene)) = (&self.scene_option, scene) {
            argv.push(opt.clone());
            argv.push(scene.to_owned());
        }
        // Lockstep runs are the tests' and must behave the same for every user: no FIFO there.
        if realtime && !lockstep {
            argv.extend(self.realtime.to_args());
        }
        argv
    }
}

/// A parsed, validated launch profile.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Profile name (file stem).
    pub name: String,
    /// Where it was loaded from.
    pub path: PathBuf,
    /// Free text.
    pub description: String,
    /// Working directory of every process (relative paths are relative to the supervisor's cwd).
    pub workdir: Option<PathBuf>,
    /// Environment for every process.
    pub env: BTreeMap<String, String>,
    /// Whether the supervisor opens its iceoryx2 link.
    pub bus: bool,
    /// Processes in start order.
    pub processes: Vec<ProcessSpec>,
}

impl Profile {
    /// Resolves `name_or_path`: a path if it contains `/` or ends in `.toml`, else
    /// `<config_dir>/launch/<name>.toml`.
    pub fn resolve(name_or_path: &str, config_dir: &Path) -> PathBuf {
        if name_or_path.contains('/') || name_or_path.ends_with(".toml") {
            PathBuf::from(name_or_path)
        } else {
            config_dir
                .join("launch")
                .join(format!("{name_or_path}.toml"))
        }
    }

    /// Loads and validates a profile file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Profile, ProfileError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Io {
            path: path.to_owned(),
            source,
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut p = Self::from_toml_str(&text, &path.display().to_string())?;
        p.name = name;
        p.path = path.to_owned();
        Ok(p)
    }

    /// Parses profile text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Profile, ProfileError> {
        let raw: RawProfile = toml::from_str(text).map_err(|e| ProfileError::Parse {
            origin: origin.to_owned(),
            message: e.to_string(),
        })?;
        let invalid = |process: &str, message: String| ProfileError::Invalid {
            origin: origin.to_owned(),
            process: process.to_owned(),
            message,
        };
        if raw.process.is_empty() {
            return Err(ProfileError::Parse {
                origin: origin.to_owned(),
                message: "no [[process]] entries".into(),
            });
        }
        let bus = raw.bus.map(|b| b.enabled).unwrap_or(true);
        let mut processes: Vec<ProcessSpec> = Vec::new();
        for rp in raw.process {
            let n = rp.name.as_str();
            if n.is_empty()
                || !n
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                return Err(invalid(n, "name must be non-empty [A-Za-z0-9_-]".into()));
            }
            if processes.iter().any(|p| p.name == n) {
                return Err(invalid(n, "duplicate process name".into()));
            }
            if rp.command.is_empty() || rp.command[0].is_empty() {
                return Err(invalid(n, "command must name a program".into()));
            }
            if let Some(c) = &rp.lockstep_command
                && (c.is_empty() || c[0].is_empty())
            {
                return Err(invalid(n, "lockstep_command must name a program".into()));
            }
            if let Some(o) = &rp.scene_option
                && !o.starts_with('-')
            {
                return Err(invalid(
                    n,
                    format!("scene_option {o:?} must be an option (e.g. \"--scene\")"),
                ));
            }
            let stop_signal = rp
                .stop_signal
                .unwrap_or_else(|| "TERM".into())
                .to_ascii_uppercase();
            let stop_signal = stop_signal
                .strip_prefix("SIG")
                .unwrap_or(&stop_signal)
                .to_owned();
            if !STOP_SIGNALS.contains(&stop_signal.as_str()) {
                return Err(invalid(
                    n,
                    format!("stop_signal {stop_signal:?} is not one of {STOP_SIGNALS:?}"),
                ));
            }
            let restart = rp.restart.unwrap_or_default();
            if restart.restart_delay_ms > restart.max_restart_delay_ms {
                return Err(invalid(
                    n,
                    "restart.restart_delay_ms exceeds restart.max_restart_delay_ms".into(),
                ));
            }
            let ready = rp.ready.unwrap_or(Readiness::None);
            if let Readiness::Log { pattern, .. } = &ready
                && pattern.is_empty()
            {
                return Err(invalid(n, "ready.pattern must not be empty".into()));
            }
            if let Readiness::Service { .. } = &ready
                && !bus
            {
                return Err(invalid(
                    n,
                    "ready.kind = \"service\" needs [bus] enabled = true".into(),
                ));
            }
            if let Readiness::Service { service, .. } = &ready
                && !READY_SERVICES.contains(&service.as_str())
            {
                return Err(invalid(
                    n,
                    format!("ready.service {service:?} is not one of {READY_SERVICES:?}"),
                ));
            }
            let realtime = rp.realtime.unwrap_or_default();
            realtime
                .validate()
                .map_err(|e| invalid(n, format!("realtime.{e}")))?;
            processes.push(ProcessSpec {
                name: rp.name,
                command: rp.command,
                lockstep_command: rp.lockstep_command,
                scene_option: rp.scene_option,
                ready,
                restart,
                stop_signal,
                stop_timeout: Duration::from_millis(rp.stop_timeout_ms.unwrap_or(3000)),
                env: rp.env,
                realtime,
            });
        }
        Ok(Profile {
            name: String::new(),
            path: PathBuf::new(),
            description: raw.description,
            workdir: raw.workdir,
            env: raw.env,
            bus,
            processes,
        })
    }

    /// The process called `name`, or an error listing the known names.
    pub fn process(&self, name: &str) -> Result<(usize, &ProcessSpec), String> {
        self.processes
            .iter()
            .enumerate()
            .find(|(_, p)| p.name == name)
            .ok_or_else(|| {
                let known: Vec<&str> = self.processes.iter().map(|p| p.name.as_str()).collect();
                format!(
                    "unknown process {name:?} (profile {:?} has: {})",
                    self.name,
                    known.join(", ")
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
description = "test"
[bus]
enabled = false
[[process]]
name = "a"
command = ["sleep", "100"]
lockstep_command = ["sleep", "200"]
ready = { kind = "delay", ms = 50 }
restart = { policy = "on-failure", max_restarts = 2, restart_delay_ms = 10, max_restart_delay_ms = 100, restart_window_s = 5 }
[[process]]
name = "b"
command = ["sh", "-c", "echo ready; sleep 100"]
ready = { kind = "log", pattern = "ready" }
stop_signal = "SIGINT"
"#;

    #[test]
    fn parses_order_readiness_and_restart_policy() {
        let p = Profile::from_toml_str(OK, "t").unwrap();
        assert_eq!(p.processes.len(), 2);
        assert!(!p.bus);
        let a = &p.processes[0];
        assert_eq!(a.name, "a");
        assert_eq!(a.ready, Readiness::Delay { ms: 50 });
        assert_eq!(a.restart.policy, RestartPolicyKind::OnFailure);
        assert_eq!(a.restart.max_restarts, 2);
        assert_eq!(a.restart.restart_window_s, 5);
        assert_eq!(a.command_for(true), ["sleep", "200"]);
        assert_eq!(a.command_for(false), ["sleep", "100"]);
        let b = &p.processes[1];
        assert_eq!(b.command_for(true), b.command.as_slice());
        assert_eq!(b.restart.policy, RestartPolicyKind::Never);
        assert_eq!(b.stop_signal, "INT");
        assert_eq!(b.ready.timeout(), Some(Duration::from_millis(20_000)));
        assert!(p.process("b").is_ok());
        let e = p.process("controller").unwrap_err();
        assert!(e.contains("controller") && e.contains("a, b"), "{e}");
    }

    #[test]
    fn bad_profiles_get_errors_that_name_the_problem() {
        let cases = [
            (OK.replace("on-failure", "sometimes"), "sometimes"),
            (OK.replace("name = \"b\"", "name = \"a\""), "duplicate"),
            (OK.replace("[\"sleep\", \"100\"]", "[]"), "command"),
            (OK.replace("SIGINT", "SIGUSR1"), "stop_signal"),
            (
                OK.replace("pattern = \"ready\"", "pattern = \"\""),
                "pattern",
            ),
            (
                OK.replace("kind = \"delay\"", "kind = \"telepathy\""),
                "telepathy",
            ),
            (OK.replace("stop_signal", "stop_sgnal"), "stop_sgnal"),
            (
                OK.replace("restart_delay_ms = 10,", "restart_delay_ms = 1000,"),
                "max_restart_delay_ms",
            ),
            ("description = \"x\"".to_string(), "no [[process]]"),
            ("[[process]\n".to_string(), "TOML"),
        ];
        for (text, needle) in cases {
            let e = Profile::from_toml_str(&text, "t").unwrap_err().to_string();
            assert!(
                e.contains(needle) || (needle == "TOML" && e.starts_with("launch profile t")),
                "error {e:?} should mention {needle:?}"
            );
        }
        let svc = OK.replace(
            "kind = \"delay\", ms = 50",
            "kind = \"service\", service = \"x\"",
        );
        let e = Profile::from_toml_str(&svc, "t").unwrap_err().to_string();
        assert!(e.contains("[bus]"), "{e}");
        let svc = svc.replace("enabled = false", "enabled = true");
        let e = Profile::from_toml_str(&svc, "t").unwrap_err().to_string();
        assert!(
            e.contains("ready.service") && e.contains("artemis/joint_state"),
            "{e}"
        );
    }

    #[test]
    fn names_resolve_to_config_launch() {
        let d = Path::new("/repo/config");
        assert_eq!(
            Profile::resolve("sim", d),
            Path::new("/repo/config/launch/sim.toml")
        );
        assert_eq!(Profile::resolve("x/y.toml", d), Path::new("x/y.toml"));
    }

    #[test]
    fn repository_profiles_parse() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/launch");
        for name in ["sim", "hardware"] {
            let p = Profile::from_file(Path::new(dir).join(format!("{name}.toml"))).unwrap();
            assert_eq!(p.name, name);
            assert!(!p.processes.is_empty());
        }
        let sim = Profile::from_file(Path::new(dir).join("sim.toml")).unwrap();
        let order: Vec<&str> = sim.processes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(order, ["sim", "safety", "controller"]);
        // Only the sim takes a scene.
        let takes: Vec<&str> = sim
            .processes
            .iter()
            .filter(|p| p.scene_option.is_some())
            .map(|p| p.name.as_str())
            .collect();
        assert_eq!(takes, ["sim"]);
        let hw = Profile::from_file(Path::new(dir).join("hardware.toml")).unwrap();
        assert!(hw.processes.iter().all(|p| p.scene_option.is_none()));
        // Real-time settings: safety first, then the sim, then the controller's two threads;
        // the hardware process keeps hw.toml's `[realtime]`.
        let prio = |p: &Profile, n: &str| p.process(n).unwrap().1.realtime.priority;
        for p in [&sim, &hw] {
            assert!(prio(p, "safety") > prio(p, "controller"), "{}", p.name);
            let c = &p.process("controller").unwrap().1.realtime;
            assert!(c.threads["planner"] < c.priority.unwrap());
        }
        assert!(prio(&sim, "safety") > prio(&sim, "sim"));
        assert!(hw.process("hardware").unwrap().1.realtime.is_empty());
        for name in ["sim-logged", "sim-live"] {
            let p = Profile::from_file(Path::new(dir).join(format!("{name}.toml"))).unwrap();
            for q in &sim.processes {
                assert_eq!(p.process(&q.name).unwrap().1.realtime, q.realtime, "{name}");
            }
        }
    }

    #[test]
    fn a_scene_is_appended_only_to_processes_that_take_one() {
        let text = OK.replace(
            "lockstep_command = [\"sleep\", \"200\"]",
            "lockstep_command = [\"sleep\", \"200\"]\nscene_option = \"--scene\"",
        );
        let p = Profile::from_toml_str(&text, "t").unwrap();
        let (a, b) = (&p.processes[0], &p.processes[1]);
        assert_eq!(
            a.argv(true, Some("/c/boxes.toml"), true),
            ["sleep", "200", "--scene", "/c/boxes.toml"]
        );
        assert_eq!(a.argv(false, None, true), ["sleep", "100"]);
        assert_eq!(b.argv(false, Some("/c/boxes.toml"), true), b.command);
        let bad = text.replace("scene_option = \"--scene\"", "scene_option = \"scene\"");
        let e = Profile::from_toml_str(&bad, "t").unwrap_err().to_string();
        assert!(e.contains("scene_option") && e.contains("\"a\""), "{e}");
    }

    #[test]
    fn realtime_settings_become_options_in_real_time_only() {
        let text = OK.replace(
            "stop_signal = \"SIGINT\"",
            "stop_signal = \"SIGINT\"\nrealtime = { priority = 75, threads = { planner = 70 }, lock_memory = true, cpus = [1] }",
        );
        let p = Profile::from_toml_str(&text, "config/launch/t.toml").unwrap();
        let (a, b) = (&p.processes[0], &p.processes[1]);
        assert!(a.realtime.is_empty());
        let rt = [
            "--rt-priority",
            "75",
            "--rt-thread",
            "planner=70",
            "--rt-lock-memory",
            "--rt-cpus",
            "1",
        ];
        assert_eq!(b.argv(false, None, true)[3..], rt);
        // Not in lockstep, not with `up --no-realtime`.
        assert_eq!(b.argv(true, None, true), b.command);
        assert_eq!(b.argv(false, None, false), b.command);
    }

    #[test]
    fn bad_realtime_settings_name_the_profile_process_and_field() {
        let base = OK.replace(
            "stop_signal = \"SIGINT\"",
            "stop_signal = \"SIGINT\"\nrealtime = RT",
        );
        for (rt, needle) in [
            (
                "{ priority = 120 }",
                "realtime.priority = 120 is not a SCHED_FIFO priority (1..=99)",
            ),
            ("{ priority = 0 }", "realtime.priority = 0"),
            (
                "{ threads = { planner = 100 } }",
                "realtime.threads.planner = 100",
            ),
            ("{ cpus = [0, 0] }", "realtime.cpus: CPU 0 is listed twice"),
            ("{ cpus = [-2] }", "realtime.cpus: -2"),
        ] {
            let e = Profile::from_toml_str(&base.replace("RT", rt), "config/launch/x.toml")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("config/launch/x.toml")
                    && e.contains("process \"b\"")
                    && e.contains(needle),
                "{rt}: {e}"
            );
        }
        for (rt, needle) in [
            ("{ priority = \"high\" }", "priority"),
            ("{ prio = 5 }", "prio"),
            ("{ lock_memory = 1 }", "lock_memory"),
        ] {
            let e = Profile::from_toml_str(&base.replace("RT", rt), "config/launch/x.toml")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("config/launch/x.toml") && e.contains(needle),
                "{rt}: {e}"
            );
        }
    }
}
