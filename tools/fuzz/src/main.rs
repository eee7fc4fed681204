//! `artemis-fuzz`: runs one fuzz target (`artemis-fuzz TARGET --iterations N --seed S`),
//! replays a saved failing input (`--replay FILE`) or lists the targets (`--list`).
//! Exit codes: 0 no failure, 1 a failure (or a target that cannot be built), 2 usage.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use artemis_fuzz::{FailureKind, RunOptions, TARGET_NAMES};

/// Fuzz the stack's parsers, loaders and controller inputs (stable toolchain).
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-fuzz", version, args_override_self = true)]
struct Args {
    /// The target (see --list).
    #[arg(value_name = "TARGET", required_unless_present = "list", value_parser = clap::builder::PossibleValuesParser::new(TARGET_NAMES))]
    target: Option<String>,
    /// List the targets and what each checks.
    #[arg(long)]
    list: bool,
    /// Generated inputs to run.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 100_000,
        allow_negative_numbers = true
    )]
    iterations: u64,
    /// Seed of the generator (input i depends only on seed and i).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 1,
        allow_negative_numbers = true
    )]
    seed: u64,
    /// Stop after this many seconds even if fewer than N inputs have run.
    #[arg(long, value_name = "SECONDS", value_parser = clap::value_parser!(u64).range(1..), allow_negative_numbers = true)]
    max_time: Option<u64>,
    /// Run this saved input once instead of generating (a file written after a failure).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["iterations", "max_time"])]
    replay: Option<PathBuf>,
    /// Where a failing input is written.
    #[arg(long, value_name = "DIR", default_value = "target/fuzz-failures")]
    crash_dir: PathBuf,
    /// The repository whose config/ and models/ give the seeds.
    #[arg(long, value_name = "DIR", default_value = ".")]
    root: PathBuf,
}

fn main() -> ExitCode {
    let args: Args = clap::Parser::parse();
    if args.list {
        return match artemis_fuzz::all_targets(&args.root) {
            Ok(ts) => {
                for t in ts {
                    println!("{:16} {}", t.name(), t.describe());
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("artemis-fuzz: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let name = args.target.as_deref().unwrap_or_default();
    let mut target = match artemis_fuzz::target(&args.root, name) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("artemis-fuzz: {e} (run from the repository root or give --root)");
            return ExitCode::FAILURE;
        }
    };
    if let Some(file) = &args.replay {
        let input = match std::fs::read(file) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("artemis-fuzz: --replay {}: {e}", file.display());
                return ExitCode::FAILURE;
            }
        };
        return match artemis_fuzz::run_one(target.as_mut(), &input) {
            Ok(()) => {
                println!("{name}: {} passes ({} bytes)", file.display(), input.len());
                ExitCode::SUCCESS
            }
            Err(FailureKind::Panic(m)) => {
                eprintln!("{name}: {} panics: {m}", file.display());
                ExitCode::FAILURE
            }
            Err(FailureKind::Property(m)) => {
                eprintln!("{name}: {} violates a property: {m}", file.display());
                ExitCode::FAILURE
            }
        };
    }
    let options = RunOptions {
        seed: args.seed,
        iterations: args.iterations,
        max_time: args.max_time.map(Duration::from_secs),
        crash_dir: Some(args.crash_dir.clone()),
        progress_every: (args.iterations / 10).max(1),
    };
    let report = artemis_fuzz::fuzz(target.as_mut(), &options, |n, t| {
        eprintln!("{name}: {n} inputs, {:.1} s", t.as_secs_f64());
    });
    println!(
        "{name}: seed {} inputs {} bytes {} time {:.1} s rate {:.0}/s failures {}",
        args.seed,
        report.inputs,
        report.bytes,
        report.elapsed.as_secs_f64(),
        report.rate(),
        u8::from(report.failure.is_some())
    );
    if let Some(s) = target.stats() {
        println!("{name}: {s}");
    }
    match report.failure {
        None => ExitCode::SUCCESS,
        Some(f) => {
            eprintln!("artemis-fuzz: {f}");
            ExitCode::FAILURE
        }
    }
}
