//! `artemis-teleop`: drive the operator set-point from a gamepad or the keyboard, through a
//! running supervisor (`artemis up`), which alone publishes it on the bus.
//!
//! Exit codes: 0 quit, 1 no supervisor / bad config / input lost, 2 usage error, 130 signal.
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use artemis_control::config::ControllerConfig;
use artemis_operator::client::request;
use artemis_operator::protocol::Request;
use artemis_teleop::gamepad::Gamepad;
use artemis_teleop::keyboard::{Keyboard, RawTerminal, install_stop_signals};
use artemis_teleop::mapping::{gamepad_help, keyboard_help};
use artemis_teleop::{End, Input, SocketSupervisor, Teleop};
use clap::Parser;

/// Drive the ARTEMIS operator set-point (mode, velocities, CoM height, body orientation,
/// lift-off percentage) from a gamepad or, without one, the keyboard. Every change goes to the
/// supervisor started by `artemis up`, as `artemis command` does; values are clamped to the
/// controller's limits and the clamp is reported.
#[derive(Parser, Debug)]
#[command(name = "artemis-teleop", version)]
struct Args {
    /// Use the keyboard even if a gamepad is connected.
    #[arg(long)]
    keyboard: bool,
    /// The supervisor's run directory (default: $ARTEMIS_RUN_DIR, else
    /// $XDG_RUNTIME_DIR/artemis, else /tmp/artemis-$USER).
    #[arg(long, value_name = "DIR")]
    run_dir: Option<PathBuf>,
    /// Controller configuration whose `[operator]` limits the teleop clamps to.
    #[arg(long, value_name = "FILE", default_value = "config/controller.toml")]
    controller_config: PathBuf,
    /// How long to wait for the supervisor's answer to one update, in ms.
    #[arg(long, value_name = "MS", default_value_t = 5000)]
    timeout_ms: u64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let cfg = match ControllerConfig::from_file(&args.controller_config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!(
                "artemis-teleop: {e} (run from the repository root or give --controller-config)"
            );
            return ExitCode::from(1);
        }
    };
    let run_dir = args
        .run_dir
        .unwrap_or_else(artemis_operator::default_run_dir);
    let status = match request(&run_dir, &Request::Status, Duration::from_secs(10)) {
        Ok(r) => r.status,
        Err(e) => {
            eprintln!("artemis-teleop: {e}");
            return ExitCode::from(1);
        }
    };
    let mut teleop = Teleop::new(
        cfg.operator,
        Teleop::start_values(status.as_ref(), &cfg.operator),
    );
    if let Err(e) = install_stop_signals() {
        eprintln!("artemis-teleop: {e}");
        return ExitCode::from(1);
    }
    let gamepad = if args.keyboard {
        None
    } else {
        match Gamepad::open() {
            Ok(g) => Some(g),
            Err(e) => {
                println!("artemis-teleop: {e}: using the keyboard");
                None
            }
        }
    };
    let (mut input, _raw): (Box<dyn Input>, Option<RawTerminal>) = match gamepad {
        Some(g) => {
            println!("artemis-teleop: gamepad {}", g.name());
            print!("{}", gamepad_help());
            (Box::new(g), None)
        }
        None => {
            let raw = match RawTerminal::enable() {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("artemis-teleop: {e}");
                    return ExitCode::from(1);
                }
            };
            print!("{}", keyboard_help());
            if raw.is_none() {
                println!("(stdin is not a terminal: reading its bytes as keys; its end quits)");
            }
            (Box::new(Keyboard::new()), raw)
        }
    };
    println!(
        "supervisor {}  limits from {}",
        run_dir.display(),
        args.controller_config.display()
    );
    println!("holding: {}", teleop.summary());
    let mut sup = SocketSupervisor {
        run_dir,
        timeout: Duration::from_millis(args.timeout_ms),
    };
    let end = artemis_teleop::run(
        &mut teleop,
        input.as_mut(),
        &mut sup,
        &mut std::io::stdout(),
    );
    match end {
        End::Quit => ExitCode::SUCCESS,
        End::Signal => ExitCode::from(130),
        End::InputLost(_) => ExitCode::from(1),
    }
}
