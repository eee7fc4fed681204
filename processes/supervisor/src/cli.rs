//! The command line of `artemis` (clap): the global options, one subcommand per request, and
//! the set-point options of `artemis command`. Options are order-free; the global ones may
//! come before or after the subcommand. A usage error exits 2 with clap's message naming the
//! option.

use crate::protocol::Setpoint;
use crate::setpoint::{MODES, mode_cli_name, parse_mode};
use std::path::PathBuf;

/// Start, watch, kill, restart and stop the ARTEMIS process set, and command the operator
/// set-point. Exit codes: 0 success, 1 operational error (unknown process, bad profile, no
/// supervisor running, re-arm refused, bring-up failed), 2 usage error.
#[derive(clap::Parser, Debug)]
#[command(
    name = "artemis",
    version,
    subcommand_required = true,
    after_help = "environment: ARTEMIS_RUN_DIR (the default --run-dir)"
)]
pub struct Cli {
    /// The supervisor's run directory (control socket, process logs) [default:
    /// $ARTEMIS_RUN_DIR, else $XDG_RUNTIME_DIR/artemis, else /tmp/artemis-$USER].
    #[arg(long, value_name = "DIR", global = true)]
    pub run_dir: Option<PathBuf>,
    /// Configuration folder: launch profiles in launch/NAME.toml, scenes in scenes/NAME.toml.
    #[arg(long, value_name = "DIR", default_value = "config", global = true)]
    pub config_dir: PathBuf,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(clap::Subcommand, Debug, Clone, PartialEq)]
pub enum Command {
    /// Start the profile's processes and supervise them until Ctrl-C or `artemis down`.
    Up {
        /// Launch profile: a name (<config-dir>/launch/NAME.toml) or a file (contains `/` or
        /// ends in `.toml`).
        #[arg(long, value_name = "NAME|PATH", default_value = "sim")]
        profile: String,
        /// Start every process with its `lockstep_command` (deterministic sim runs; the
        /// profile's `realtime` settings are not applied).
        #[arg(long)]
        lockstep: bool,
        /// Do not hand the processes the profile's `realtime` settings (SCHED_FIFO, mlockall,
        /// CPU affinity): every process on the default scheduler.
        #[arg(long)]
        no_realtime: bool,
        /// The sim's terrain: a name (<config-dir>/scenes/NAME.toml) or a scene file; must
        /// exist [default: the sim's own, flat].
        #[arg(long, value_name = "NAME|FILE")]
        scene: Option<String>,
        /// No live status lines.
        #[arg(long)]
        quiet: bool,
    },
    /// Each process's pid and state, the safety state and the last trip.
    Status {
        /// Print the status as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Signal a process; a killed process is not restarted.
    Kill {
        /// The process, by its name in the profile.
        process: String,
        /// The signal: KILL, TERM, INT, HUP, STOP or CONT.
        #[arg(long, value_name = "SIGNAL", default_value = "KILL")]
        signal: String,
        /// Print the supervisor's status after it as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Stop (stop_signal, then SIGKILL) and start one process, leaving the others running.
    Restart {
        /// The process, by its name in the profile.
        process: String,
        /// Print the supervisor's status after it as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Operator re-arm: clears a latched HALT_DAMPING if its cause is gone, and requests a
    /// controller mode.
    Rearm {
        /// The mode to request with the re-arm (`none` keeps the current request).
        #[arg(long, default_value = "stand", value_parser = ["stand", "passive", "none"])]
        mode: String,
        /// Print the supervisor's status after it as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Set operator set-point fields and the requested mode (published at 10 Hz); prints what
    /// the controller has in force.
    #[command(after_help = COMMAND_NOTES)]
    Command(CommandArgs),
    /// Simulation only: engage or release the gantry holding the pelvis, or move its anchor
    /// (`gantry height 2.4`). The hardware profile refuses it.
    Gantry {
        /// `on`, `off`, or `height` followed by the anchor height in m.
        #[arg(value_parser = ["on", "off", "height"])]
        action: String,
        /// With `height`: the anchor height above the floor, m.
        #[arg(value_name = "H", value_parser = finite, allow_hyphen_values = true)]
        height: Option<f64>,
        /// Print the supervisor's status after it as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Simulation only: stop the controller, put the robot back at the stand keyframe with zero
    /// velocity (held), start the controller again (PASSIVE); `artemis rearm` then stands it.
    /// The hardware profile refuses it.
    Reset {
        /// Print the supervisor's status after it as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Stop every process (reverse start order) and the supervisor.
    Down {
        /// Print the supervisor's last status as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// The notes under `artemis command --help`.
pub const COMMAND_NOTES: &str = "\
Sets the given fields of the operator set-point (the others keep their value) and the
requested mode; the supervisor publishes the whole set-point at 10 Hz. Waits up to 1.5 s for
the controller to report it in force and prints what is in force, what the controller clamped
(requested vs applied) and a refused mode. Values are not range-checked here: the limits are
the controller's, which clamps and says so.
exit codes: 0 accepted (also when clamped), 1 no controller answered or it did not take the
command up in time, 2 usage error, 3 the controller refused the mode";

/// The options of `artemis command`: each sets one field of the operator set-point. Each may
/// be given once; at least one besides `--json` is needed.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct CommandArgs {
    /// Requested controller mode: passive, stand, balance, walk or run (any case).
    #[arg(long, value_name = "MODE", value_parser = mode)]
    pub mode: Option<String>,
    /// Forward velocity, m/s (body frame).
    #[arg(long, value_name = "M/S", value_parser = finite, allow_hyphen_values = true)]
    pub vx: Option<f64>,
    /// Lateral velocity, m/s (body frame).
    #[arg(long, value_name = "M/S", value_parser = finite, allow_hyphen_values = true)]
    pub vy: Option<f64>,
    /// Yaw rate, rad/s.
    #[arg(long, value_name = "RAD/S", value_parser = finite, allow_hyphen_values = true)]
    pub yaw_rate: Option<f64>,
    /// CoM height above the ground (com_height), m.
    #[arg(long, value_name = "M", value_parser = finite, allow_hyphen_values = true)]
    pub height: Option<f64>,
    /// Body roll, rad.
    #[arg(long, value_name = "RAD", value_parser = finite, allow_hyphen_values = true)]
    pub roll: Option<f64>,
    /// Body pitch, rad.
    #[arg(long, value_name = "RAD", value_parser = finite, allow_hyphen_values = true)]
    pub pitch: Option<f64>,
    /// Body yaw relative to the heading held when the behaviour started, rad.
    #[arg(long, value_name = "RAD", value_parser = finite, allow_hyphen_values = true)]
    pub yaw: Option<f64>,
    /// Lift-off percentage (Eq. 3.6), a fraction.
    #[arg(long, value_name = "FRACTION", value_parser = finite, allow_hyphen_values = true)]
    pub lift_off: Option<f64>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

impl CommandArgs {
    /// The set-point these options give, or `None` if they give nothing to command.
    pub fn setpoint(&self) -> Option<Setpoint> {
        let sp = Setpoint {
            mode: self.mode.clone(),
            vx: self.vx,
            vy: self.vy,
            yaw_rate: self.yaw_rate,
            com_height: self.height,
            roll: self.roll,
            pitch: self.pitch,
            yaw: self.yaw,
            lift_off_percentage: self.lift_off,
        };
        (sp != Setpoint::default()).then_some(sp)
    }
}

/// A mode name, any case, as its lower-case CLI name.
fn mode(s: &str) -> Result<String, String> {
    parse_mode(s).map(mode_cli_name).map_err(|_| {
        format!(
            "unknown mode {s:?} (one of {})",
            MODES.map(mode_cli_name).join(", ")
        )
    })
}

/// A finite number.
fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| "not a number".to_string())?;
    if !v.is_finite() {
        return Err("not a finite number".into());
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn cli(s: &str) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("artemis").chain(s.split_whitespace()))
    }

    fn command(s: &str) -> Result<CommandArgs, String> {
        match cli(&format!("command {s}"))
            .map_err(|e| e.to_string())?
            .command
        {
            Command::Command(c) => Ok(c),
            other => panic!("{other:?}"),
        }
    }

    fn parse(s: &str) -> Setpoint {
        command(s)
            .unwrap()
            .setpoint()
            .expect("something to command")
    }

    #[test]
    fn parses_every_option_in_any_order() {
        let a = parse("--mode balance --height 0.85 --roll 0 --pitch 0.1 --yaw 0");
        let b = parse("--yaw 0 --pitch 0.1 --height 0.85 --roll 0 --mode Balance");
        assert_eq!(a, b);
        assert_eq!(a.mode.as_deref(), Some("balance"));
        assert_eq!(
            (a.com_height, a.roll, a.pitch, a.yaw),
            (Some(0.85), Some(0.0), Some(0.1), Some(0.0))
        );
        assert_eq!(
            (a.vx, a.vy, a.yaw_rate, a.lift_off_percentage),
            (None, None, None, None)
        );
        let c = parse("--vx -0.3 --vy 1e-1 --yaw-rate -.5 --lift-off 0.6 --json");
        assert_eq!(
            (c.vx, c.vy, c.yaw_rate, c.lift_off_percentage, c.mode),
            (Some(-0.3), Some(0.1), Some(-0.5), Some(0.6), None)
        );
        assert!(command("--vx 1 --json").unwrap().json);
        for m in ["passive", "stand", "balance", "walk", "run"] {
            assert_eq!(parse(&format!("--mode {m}")).mode.as_deref(), Some(m));
        }
        // Global options anywhere.
        let g = cli("command --vx 1 --run-dir /tmp/x --config-dir cfg").unwrap();
        assert_eq!(g.run_dir, Some(PathBuf::from("/tmp/x")));
        assert_eq!(g.config_dir, PathBuf::from("cfg"));
        assert_eq!(cli("status").unwrap().config_dir, PathBuf::from("config"));
    }

    #[test]
    fn bad_values_and_unknown_modes_are_refused_naming_the_option() {
        let err = |s: &str| command(s).unwrap_err();
        let has = |s: &str, needles: &[&str]| {
            let e = err(s);
            for n in needles {
                assert!(e.contains(n), "{s}: {n:?} not in {e}");
            }
        };
        has("--vx fast", &["'--vx <M/S>'", "not a number"]);
        has("--pitch NaN", &["'--pitch <RAD>'", "not a finite number"]);
        has("--height inf", &["'--height <M>'", "not a finite number"]);
        has("--yaw -infinity", &["'--yaw <RAD>'", "not a finite number"]);
        has(
            "--lift-off 0.5.1",
            &["'--lift-off <FRACTION>'", "not a number"],
        );
        // A value may start with `-` (`-.5`, `-inf`), so a missing one takes the next option
        // as its value; that is refused, never silently used.
        has("--vx --json", &["'--vx <M/S>'", "not a number"]);
        assert!(command("--vx --vy 1").is_err());
        has("--mode balance --roll", &["--roll"]);
        has(
            "--mode jump",
            &[
                "--mode",
                "unknown mode \"jump\"",
                "passive, stand, balance, walk, run",
            ],
        );
        has("--mode none", &["--mode", "unknown mode"]);
        has("--vx 1 --vx 2", &["--vx", "cannot be used multiple times"]);
        has("--speed 1", &["--speed"]);
        assert_eq!(command("").unwrap().setpoint(), None);
        assert_eq!(command("--json").unwrap().setpoint(), None);
    }

    #[test]
    fn subcommands_keep_their_options_and_defaults() {
        let c = |s: &str| cli(s).unwrap().command;
        assert_eq!(
            c("up"),
            Command::Up {
                profile: "sim".into(),
                lockstep: false,
                no_realtime: false,
                scene: None,
                quiet: false
            }
        );
        assert_eq!(
            c("up --quiet --scene boxes --lockstep --no-realtime --profile hw"),
            Command::Up {
                profile: "hw".into(),
                lockstep: true,
                no_realtime: true,
                scene: Some("boxes".into()),
                quiet: true
            }
        );
        assert_eq!(
            c("kill --signal STOP sim"),
            Command::Kill {
                process: "sim".into(),
                signal: "STOP".into(),
                json: false
            }
        );
        assert_eq!(
            c("rearm"),
            Command::Rearm {
                mode: "stand".into(),
                json: false
            }
        );
        assert_eq!(c("status --json"), Command::Status { json: true });
        assert_eq!(
            c("gantry height 2.4"),
            Command::Gantry {
                action: "height".into(),
                height: Some(2.4),
                json: false
            }
        );
        assert_eq!(c("reset --json"), Command::Reset { json: true });
        assert!(cli("gantry up").is_err());
        assert!(cli("gantry height x").is_err());
        assert!(cli("rearm --mode walk").is_err());
        assert!(cli("kill").is_err());
        assert!(cli("restart").is_err());
        assert!(cli("up --json").is_err());
        assert!(cli("frobnicate").is_err());
        assert!(cli("").is_err());
    }
}
