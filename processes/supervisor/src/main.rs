//! `artemis`: start, watch, kill, restart and stop the ARTEMIS process set.

use artemis_operator::default_run_dir;
use artemis_supervisor::client::{format_command_report, format_status, request};
use artemis_supervisor::daemon::{Daemon, DaemonOptions};
use artemis_supervisor::link::{Link, NoLink};
use artemis_supervisor::profile::Profile;
use artemis_supervisor::protocol::{CommandOutcome, Request, Setpoint};
use artemis_supervisor::setpoint::{COMMAND_USAGE, CommandLine, parse_command_args};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

const USAGE: &str = "\
usage: artemis [--run-dir DIR] [--config-dir DIR] COMMAND
commands:
  up [--profile NAME|PATH] [--lockstep] [--scene NAME|FILE] [--quiet]
                         start the profile's processes (default profile: sim) and supervise
                         them until Ctrl-C or `artemis down`; --scene picks the sim's terrain
                         (config/scenes/NAME.toml, default flat)
  status [--json]        each process's pid and state, the safety state and the last trip
  kill PROCESS [--signal KILL|TERM|INT|HUP|STOP|CONT]
                         signal a process (default KILL); killed processes are not restarted
  restart PROCESS        stop and start one process, leaving the others running
  rearm [--mode stand|passive|none]
                         operator re-arm: clears a latched HALT_DAMPING if its cause is gone,
                         and requests a controller mode (default stand)
  command [--mode passive|stand|balance|walk|run] [--vx M/S] [--vy M/S] [--yaw-rate RAD/S]
          [--height M] [--roll RAD] [--pitch RAD] [--yaw RAD] [--lift-off FRACTION] [--json]
                         set operator set-point fields and the requested mode (published at
                         10 Hz); prints what the controller has in force (`command --help`)
  down                   stop every process (reverse start order) and the supervisor
environment: ARTEMIS_RUN_DIR (default $XDG_RUNTIME_DIR/artemis or /tmp/artemis-$USER)";

fn usage_error(msg: &str) -> ExitCode {
    eprintln!("artemis: {msg}\n{USAGE}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut run_dir = default_run_dir();
    let mut config_dir = PathBuf::from("config");
    // Global options before the command.
    while let Some(a) = args.first().cloned() {
        match a.as_str() {
            "--run-dir" | "--config-dir" => {
                if args.len() < 2 {
                    return usage_error(&format!("{a} needs a value"));
                }
                let v = PathBuf::from(args.remove(1));
                args.remove(0);
                if a == "--run-dir" {
                    run_dir = v;
                } else {
                    config_dir = v;
                }
            }
            "-h" | "--help" | "help" => {
                println!("{USAGE}");
                return ExitCode::SUCCESS;
            }
            _ => break,
        }
    }
    if args.is_empty() {
        return usage_error("missing command");
    }
    let cmd = args.remove(0);
    if cmd == "command" {
        return match parse_command_args(&args) {
            Ok(CommandLine::Help) => {
                println!("{COMMAND_USAGE}");
                ExitCode::SUCCESS
            }
            Ok(CommandLine::Send { setpoint, json }) => command(&run_dir, setpoint, json),
            Err(e) => {
                eprintln!("artemis: {e}\n{COMMAND_USAGE}");
                ExitCode::from(2)
            }
        };
    }
    let mut flags = Flags::new(args);
    let req = match cmd.as_str() {
        "up" => {
            let profile = flags.value("--profile").unwrap_or_else(|| "sim".into());
            let lockstep = flags.switch("--lockstep");
            let quiet = flags.switch("--quiet");
            let scene = flags.value("--scene");
            if let Some(e) = flags.leftover() {
                return usage_error(&e);
            }
            let scene = match scene.map(|s| resolve_scene(&s, &config_dir)).transpose() {
                Ok(s) => s,
                Err(e) => return usage_error(&e),
            };
            return up(&profile, lockstep, scene, quiet, run_dir, &config_dir);
        }
        "status" => Request::Status,
        "down" => Request::Down,
        "rearm" => Request::Rearm {
            mode: flags.value("--mode").unwrap_or_else(|| "stand".into()),
        },
        "kill" | "restart" => {
            let Some(process) = flags.positional() else {
                return usage_error(&format!("{cmd} needs a PROCESS name"));
            };
            if cmd == "kill" {
                Request::Kill {
                    process,
                    signal: flags.value("--signal").unwrap_or_else(|| "KILL".into()),
                }
            } else {
                Request::Restart { process }
            }
        }
        other => return usage_error(&format!("unknown command {other:?}")),
    };
    let json = flags.switch("--json");
    if let Some(e) = flags.leftover() {
        return usage_error(&e);
    }
    if let Request::Rearm { mode } = &req
        && !["stand", "passive", "none"].contains(&mode.as_str())
    {
        return usage_error(&format!(
            "--mode {mode:?} is not one of stand, passive, none"
        ));
    }
    let timeout = match req {
        Request::Down | Request::Restart { .. } => Duration::from_secs(120),
        _ => Duration::from_secs(30),
    };
    match request(&run_dir, &req, timeout) {
        Err(e) => {
            eprintln!("artemis: {e}");
            ExitCode::FAILURE
        }
        Ok(resp) => {
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&resp.status).unwrap_or_default()
                );
            } else {
                if !(req == Request::Status && resp.ok) {
                    println!("{}", resp.message);
                }
                if let (Request::Status, Some(s)) = (&req, &resp.status) {
                    print!("{}", format_status(s));
                }
            }
            if resp.ok {
                ExitCode::SUCCESS
            } else {
                if json {
                    eprintln!("artemis: {}", resp.message);
                }
                ExitCode::FAILURE
            }
        }
    }
}

/// `artemis command`: exit 0 accepted (also when clamped), 3 mode refused, 1 otherwise.
fn command(run_dir: &std::path::Path, setpoint: Setpoint, json: bool) -> ExitCode {
    let resp = match request(
        run_dir,
        &Request::Command { setpoint },
        Duration::from_secs(10),
    ) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("artemis: {e}");
            return ExitCode::FAILURE;
        }
    };
    let Some(report) = &resp.command else {
        eprintln!("artemis: {}", resp.message);
        return ExitCode::FAILURE;
    };
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(report).unwrap_or_default()
        );
    } else {
        println!("{}", resp.message);
        print!("{}", format_command_report(report));
    }
    match report.outcome {
        CommandOutcome::Accepted => ExitCode::SUCCESS,
        CommandOutcome::Refused => ExitCode::from(3),
        CommandOutcome::Unconfirmed | CommandOutcome::NoAnswer => ExitCode::FAILURE,
    }
}

/// `up --scene NAME_OR_FILE`: a path if it contains `/` or ends in `.toml`, else
/// `<config-dir>/scenes/NAME.toml` (the sim's own rule). The file must exist; the sim gets its
/// absolute path, so a profile `workdir` does not change which file it reads.
fn resolve_scene(scene: &str, config_dir: &std::path::Path) -> Result<String, String> {
    let path = if scene.contains('/') || scene.ends_with(".toml") {
        PathBuf::from(scene)
    } else {
        config_dir.join("scenes").join(format!("{scene}.toml"))
    };
    let abs = path
        .canonicalize()
        .map_err(|e| format!("--scene {scene:?}: no scene file {} ({e})", path.display()))?;
    Ok(abs.display().to_string())
}

fn up(
    profile: &str,
    lockstep: bool,
    scene: Option<String>,
    quiet: bool,
    run_dir: PathBuf,
    config_dir: &std::path::Path,
) -> ExitCode {
    let path = Profile::resolve(profile, config_dir);
    let profile = match Profile::from_file(&path) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("artemis: {e}");
            return ExitCode::FAILURE;
        }
    };
    if scene.is_some() && !profile.processes.iter().any(|p| p.scene_option.is_some()) {
        eprintln!(
            "artemis: --scene: launch profile {} has no process that takes a scene \
             (no scene_option in {})",
            profile.name,
            profile.path.display()
        );
        return ExitCode::from(2);
    }
    let link: Box<dyn Link> = if profile.bus {
        match artemis_supervisor::bus::BusLink::open() {
            Ok(l) => Box::new(l),
            Err(e) => {
                eprintln!("artemis: cannot open the iceoryx2 bus: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        Box::new(NoLink)
    };
    let opts = DaemonOptions {
        profile,
        lockstep,
        scene,
        run_dir,
        live_status: !quiet,
    };
    match Daemon::new(opts, link).and_then(|d| d.run()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Minimal flag parser: `--name value`, `--switch`, and positionals, in any order.
struct Flags(Vec<String>);

impl Flags {
    fn new(a: Vec<String>) -> Self {
        Flags(a)
    }
    fn switch(&mut self, name: &str) -> bool {
        let n = self.0.len();
        self.0.retain(|a| a != name);
        self.0.len() != n
    }
    fn value(&mut self, name: &str) -> Option<String> {
        let i = self.0.iter().position(|a| a == name)?;
        if i + 1 >= self.0.len() {
            self.0.remove(i);
            self.0.push(format!("{name} needs a value"));
            return None;
        }
        self.0.remove(i);
        Some(self.0.remove(i))
    }
    fn positional(&mut self) -> Option<String> {
        let i = self.0.iter().position(|a| !a.starts_with("--"))?;
        Some(self.0.remove(i))
    }
    fn leftover(&self) -> Option<String> {
        self.0.first().map(|a| {
            if a.ends_with("needs a value") {
                a.clone()
            } else {
                format!("unexpected argument {a:?}")
            }
        })
    }
}
