//! `artemis-replay LOG.mcap [--config config/controller.toml] [--tol 1e-9]`: replays the
//! logged inputs through a fresh controller and reports where its commands differ from the
//! logged ones (exit status 1 if they do). See `artemis_replay`.

use artemis_control::{Controller, ControllerConfig};
use std::process::ExitCode;

/// Replays the logged inputs of an artemis-logger MCAP file through a fresh controller and
/// reports where its commands differ from the logged ones. Exit status: 0 identical within the
/// tolerance, 1 they differ, 2 usage error or unreadable log/config.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-replay", version, args_override_self = true)]
struct Args {
    /// The log to replay (MCAP, from artemis-logger).
    #[arg(value_name = "LOG.mcap")]
    input: String,
    /// Controller configuration to replay with (should be the one the log was recorded with).
    #[arg(long, value_name = "FILE", default_value = "config/controller.toml")]
    config: String,
    /// Largest difference (absolute, per command field) still counted as equal; 0 = bit for bit.
    #[arg(long, value_name = "TOL", default_value_t = 1e-9, value_parser = non_negative, allow_negative_numbers = true)]
    tol: f64,
}

/// A finite number ≥ 0.
fn non_negative(v: &str) -> Result<f64, String> {
    v.parse::<f64>()
        .ok()
        .filter(|t| t.is_finite() && *t >= 0.0)
        .ok_or_else(|| "expected a non-negative number".into())
}

fn run() -> Result<bool, String> {
    let Args { input, config, tol } = clap::Parser::parse();
    let log = artemis_log::read::read_file(input.as_ref()).map_err(|e| e.to_string())?;
    let cfg = ControllerConfig::from_file(&config).map_err(|e| e.to_string())?;
    let model = artemis_model::Model::load(&cfg.urdf, &cfg.actuators).map_err(|e| e.to_string())?;
    let mut controller = Controller::new(model, cfg).map_err(|e| e.to_string())?;
    let report = artemis_replay::replay(&log, &mut controller, tol).map_err(|e| e.to_string())?;
    say(&report.table());
    Ok(report.matches())
}

/// Writes to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn say(s: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(s.as_bytes());
}

fn main() -> ExitCode {
    match run() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("artemis-replay: {e}");
            ExitCode::from(2)
        }
    }
}
