//! `artemis`: start, watch, kill, restart and stop the ARTEMIS process set.

use artemis_operator::default_run_dir;
use artemis_supervisor::cli::{Cli, Command};
use artemis_supervisor::client::{format_command_report, format_status, request};
use artemis_supervisor::daemon::{Daemon, DaemonOptions};
use artemis_supervisor::link::{Link, NoLink};
use artemis_supervisor::profile::Profile;
use artemis_supervisor::protocol::{CommandOutcome, Request, Setpoint};
use clap::{CommandFactory, Parser};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// A usage error found after parsing (clap's format, exit 2).
fn usage_error(subcommand: &str, kind: clap::error::ErrorKind, msg: String) -> ! {
    let mut cmd = Cli::command();
    cmd.build();
    match cmd.find_subcommand_mut(subcommand) {
        Some(sub) => sub.error(kind, msg).exit(),
        None => cmd.error(kind, msg).exit(),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let run_dir = cli.run_dir.unwrap_or_else(default_run_dir);
    let config_dir = cli.config_dir;
    let (req, json) = match cli.command {
        Command::Up {
            profile,
            lockstep,
            no_realtime,
            scene,
            quiet,
        } => {
            let scene = scene.map(|s| {
                resolve_scene(&s, &config_dir).unwrap_or_else(|e| {
                    usage_error("up", clap::error::ErrorKind::ValueValidation, e)
                })
            });
            return up(
                &profile,
                lockstep,
                !no_realtime,
                scene,
                quiet,
                run_dir,
                &config_dir,
            );
        }
        Command::Command(c) => {
            let Some(setpoint) = c.setpoint() else {
                usage_error(
                    "command",
                    clap::error::ErrorKind::MissingRequiredArgument,
                    "nothing to command (give --mode and/or set-point options)".into(),
                )
            };
            return command(&run_dir, setpoint, c.json);
        }
        Command::Status { json } => (Request::Status, json),
        Command::Down { json } => (Request::Down, json),
        Command::Rearm { mode, json } => (Request::Rearm { mode }, json),
        Command::Kill {
            process,
            signal,
            json,
        } => (Request::Kill { process, signal }, json),
        Command::Restart { process, json } => (Request::Restart { process }, json),
        Command::Gantry {
            action,
            height,
            json,
        } => {
            match (action.as_str(), height) {
                ("height", None) => usage_error(
                    "gantry",
                    clap::error::ErrorKind::MissingRequiredArgument,
                    "gantry height needs the anchor height H in m".into(),
                ),
                ("on" | "off", Some(_)) => usage_error(
                    "gantry",
                    clap::error::ErrorKind::UnknownArgument,
                    format!("gantry {action} takes no height"),
                ),
                _ => {}
            }
            (Request::Gantry { action, height }, json)
        }
        Command::Reset { json } => (Request::Reset, json),
    };
    let timeout = match req {
        Request::Down | Request::Restart { .. } | Request::Reset => Duration::from_secs(120),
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
    realtime: bool,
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
        realtime,
    };
    match Daemon::new(opts, link).and_then(|d| d.run()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis: {e}");
            ExitCode::FAILURE
        }
    }
}
