//! `estimation-eval`: runs the scripted motion in the MuJoCo sim (in-process, lockstep by
//! construction) and prints the estimator's errors against ground truth as Markdown.
//!
//! Usage: `estimation-eval [--duration S] [--imu-noise SEED] [--policy residual|sensor|either|both] [--drop M] [--sway RAD] [--push N] [--push-duration S] [--csv PATH]`

use std::process::ExitCode;

use artemis_estimation::FusionPolicy;
use estimation_eval::{Options, run};

/// Runs the scripted motion in the MuJoCo sim (in-process, lockstep) and prints the
/// estimator's errors against ground truth as Markdown.
#[derive(clap::Parser, Debug)]
#[command(name = "estimation-eval", version, args_override_self = true)]
struct Args {
    /// Simulated time, s.
    #[arg(long, value_name = "S", default_value_t = Options::default().duration, allow_negative_numbers = true)]
    duration: f64,
    /// Add CV7 IMU noise (bias, white noise, attitude error) with this seed (default: no noise).
    #[arg(long, value_name = "SEED", allow_negative_numbers = true)]
    imu_noise: Option<u64>,
    /// Override the contact fusion policy of `config/estimation.toml`.
    #[arg(long, value_parser = ["residual", "sensor", "either", "both"])]
    policy: Option<String>,
    /// Start this high above the `stand` keyframe, m (a touchdown at the start).
    #[arg(long = "drop", value_name = "M", default_value_t = Options::default().drop_height, allow_negative_numbers = true)]
    drop_height: f64,
    /// Ankle-pitch sway amplitude of 8–14 s, rad.
    #[arg(long, value_name = "RAD", default_value_t = Options::default().sway, allow_negative_numbers = true)]
    sway: f64,
    /// Force of each scripted push, N (0 = no pushes).
    #[arg(long = "push", value_name = "N", default_value_t = Options::default().push_force, allow_negative_numbers = true)]
    push_force: f64,
    /// Duration of each push, s.
    #[arg(long, value_name = "S", default_value_t = Options::default().push_duration, allow_negative_numbers = true)]
    push_duration: f64,
    /// Write a per-tick CSV here.
    #[arg(long, value_name = "PATH")]
    csv: Option<String>,
}

fn main() -> ExitCode {
    let a: Args = clap::Parser::parse();
    let o = Options {
        duration: a.duration,
        imu_noise_seed: a.imu_noise,
        policy: a.policy.map(|p| match p.as_str() {
            "residual" => FusionPolicy::Residual,
            "sensor" => FusionPolicy::Sensor,
            "either" => FusionPolicy::Either,
            _ => FusionPolicy::Both,
        }),
        csv: a.csv,
        drop_height: a.drop_height,
        sway: a.sway,
        push_force: a.push_force,
        push_duration: a.push_duration,
    };
    match run(&o) {
        Ok(report) => {
            println!("{}", report.markdown());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("estimation-eval: {e}");
            ExitCode::FAILURE
        }
    }
}
