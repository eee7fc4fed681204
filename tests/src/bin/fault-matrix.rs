//! `artemis-fault-matrix` (run as `tools/fault-matrix`): every fault of docs/RELIABILITY.md
//! against the lockstep process set or the device emulators, printed as a table; or, with
//! `--cycles N`, N kill/restart/re-arm cycles of the controller through the supervisor. Exits 1
//! if any row's observed state differs from the expected one (or a cycle leaves a resource
//! behind or steps past the bound).

use std::process::ExitCode;

use artemis_integration::{cycles, faults};

/// Every fault against the lockstep process set (latency in sim ticks) or the emulators (wall
/// ms); or kill/restart cycles of the controller through the supervisor.
#[derive(clap::Parser, Debug)]
#[command(name = "fault-matrix", version, args_override_self = true)]
struct Args {
    /// Run only the faults whose name starts with NAME (repeatable; see --list).
    #[arg(long, value_name = "NAME")]
    only: Vec<String>,
    /// List the faults and exit.
    #[arg(long)]
    list: bool,
    /// Run N kill/restart/re-arm cycles of the controller through the supervisor (lockstep)
    /// instead of the matrix (with --only: as well as those rows).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=10_000), allow_negative_numbers = true)]
    cycles: Option<u64>,
    /// The bound on the applied torque step at a re-arm, N·m.
    #[arg(long, value_name = "NM", default_value_t = 5.0, value_parser = bound, allow_negative_numbers = true)]
    max_tau_step: f64,
}

fn bound(s: &str) -> Result<f64, String> {
    s.parse()
        .ok()
        .filter(|v: &f64| v.is_finite() && *v >= 0.0)
        .ok_or_else(|| "must be a finite number >= 0".into())
}

fn main() -> ExitCode {
    let args: Args = clap::Parser::parse();
    let all = faults::all();
    if args.list {
        for f in &all {
            println!("{:28} {}", f.name, f.what);
        }
        return ExitCode::SUCCESS;
    }
    let mut pass = true;
    if !args.only.is_empty() || args.cycles.is_none() {
        let unknown: Vec<_> = args
            .only
            .iter()
            .filter(|o| !all.iter().any(|f| f.name.starts_with(o.as_str())))
            .collect();
        if !unknown.is_empty() {
            <Args as clap::CommandFactory>::command()
                .error(
                    clap::error::ErrorKind::InvalidValue,
                    format!("--only: no fault named {unknown:?} (see --list)"),
                )
                .exit();
        }
        let chosen: Vec<_> = all
            .into_iter()
            .filter(|f| {
                args.only.is_empty() || args.only.iter().any(|o| f.name.starts_with(o.as_str()))
            })
            .collect();
        let rows = faults::run(&chosen);
        print!("{}", faults::table(&rows));
        let failed = rows.iter().filter(|r| !r.pass).count();
        println!(
            "\n{} of {} rows as expected",
            rows.len() - failed,
            rows.len()
        );
        pass &= failed == 0;
    }
    if let Some(n) = args.cycles {
        match cycles::run(n as usize, |k, c| {
            eprintln!(
                "fault-matrix: cycle {}: dead nodes {}, zombies {}, shm {}, torque step {:.3} N·m, q_des step {:.4} rad, {:.1} s{}",
                k + 1,
                c.dead_nodes,
                c.zombies,
                c.shm,
                c.tau_step.0,
                c.q_des_step.0,
                c.secs,
                c.refused
                    .as_ref()
                    .map(|r| format!(" (first re-arm refused, reset: {r})"))
                    .unwrap_or_default()
            )
        }) {
            Ok(r) => {
                print!("{}", cycles::summary(&r));
                let problems = cycles::problems(&r, args.max_tau_step);
                for p in &problems {
                    println!("FAIL: {p}");
                }
                if problems.is_empty() {
                    println!(
                        "\n{n} cycles: nothing left behind, every re-arm step within {} N·m",
                        args.max_tau_step
                    );
                }
                pass &= problems.is_empty();
            }
            Err(e) => {
                println!("FAIL: the cycles stopped: {e}");
                pass = false;
            }
        }
    }
    if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
