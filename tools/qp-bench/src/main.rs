//! `artemis-qp-bench FILE [--wbc config/wbc.toml] [--set K=V,...] [--sweep] [--repeat R]
//! [--json OUT]`: solves every QP of an export (`artemis-controller --export-qp`) with clarabel
//! and reports solve times, iterations, statuses and accuracy (see `artemis_qp_bench`).
//!
//! The base settings are the `[solver]` table of `--wbc` (what the controller runs); `--set`
//! changes clarabel settings on top (`tol=1e-6,equilibrate=false,...`, plus `mode=fresh` for a
//! new solver per QP and `eliminate_tau=true`). `--sweep` runs a fixed list of variants
//! (the settings study in docs/BENCHMARKS.md) and prints one markdown table. Accuracy is against the
//! controller's own solutions stored in the file; with the controller's settings and the
//! default update mode the bench reproduces them bit for bit. `--repeat R` solves everything R
//! times and keeps each QP's fastest time (the solutions are the same every time). `--json`
//! writes the per-QP results of the first variant for `tools/qp-compare/compare.py`.

use std::process::ExitCode;

use artemis_qp_bench::{Solve, Variant, accuracy, run, timing, variant};
use artemis_wbc::SolverSettings;
use artemis_wbc::export::read_file;

/// The settings study: name and `--set` spec on top of the configured settings.
const SWEEP: &[(&str, &str)] = &[
    ("configured (wbc.toml)", ""),
    ("fresh solver per QP", "mode=fresh"),
    ("tol 1e-6", "tol=1e-6"),
    ("tol 1e-5", "tol=1e-5"),
    ("equilibrate off", "equilibrate=false"),
    ("iterative refinement off", "iterative_refinement=false"),
    ("static reg 1e-7", "static_reg=1e-7"),
    ("static reg off", "static_reg=0"),
    ("presolve on (fresh)", "presolve=true,mode=fresh"),
    ("max_iter 8", "max_iter=8"),
    ("tol 1e-6, equilibrate off", "tol=1e-6,equilibrate=false"),
    (
        "tol 1e-6, equil. off, IR off",
        "tol=1e-6,equilibrate=false,iterative_refinement=false",
    ),
    (
        "tol 1e-5, equil. off, IR off",
        "tol=1e-5,equilibrate=false,iterative_refinement=false",
    ),
    ("eliminate τ", "eliminate_tau=true"),
    (
        "eliminate τ, tol 1e-6, equil. off, IR off",
        "eliminate_tau=true,tol=1e-6,equilibrate=false,iterative_refinement=false",
    ),
    ("condensed (q̈ eliminated)", "condense=true"),
    (
        "condensed, equilibrate off",
        "condense=true,equilibrate=false",
    ),
    (
        "condensed, tol 1e-6, equil. off, IR off",
        "condense=true,tol=1e-6,equilibrate=false,iterative_refinement=false",
    ),
];

#[derive(serde::Deserialize)]
struct WbcFile {
    solver: SolverSettings,
}

/// Solves every QP of a whole-body QP export with clarabel and reports times and accuracy.
#[derive(clap::Parser)]
#[command(name = "artemis-qp-bench", version)]
struct Args {
    /// The export (JSON Lines, `artemis-controller --export-qp`).
    file: String,
    /// WBC configuration whose `[solver]` table is the base setting.
    #[arg(long, default_value = "config/wbc.toml")]
    wbc: String,
    /// clarabel settings on top of the base (`tol=1e-6,equilibrate=false,...`).
    #[arg(long, default_value = "")]
    set: String,
    /// Run the fixed settings study and print one markdown table.
    #[arg(long)]
    sweep: bool,
    /// Solve everything R times and keep each QP's fastest time.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    repeat: u64,
    /// Write the per-QP results of the first variant here (for `tools/qp-compare`).
    #[arg(long)]
    json: Option<String>,
    /// An extra row of the sweep, `NAME:SPEC`; repeatable.
    #[arg(long = "variant", value_parser = parse_variant)]
    extra: Vec<(String, String)>,
}

fn parse_variant(v: &str) -> Result<(String, String), String> {
    let (n, s) = v
        .split_once(':')
        .ok_or_else(|| format!("{v:?}: expected NAME:SPEC"))?;
    Ok((n.to_string(), s.to_string()))
}

fn bench(
    records: &[artemis_wbc::export::QpRecord],
    v: &Variant,
    repeat: usize,
) -> Result<Vec<Solve>, String> {
    let mut best = run(records, v)?;
    for _ in 1..repeat {
        for (b, s) in best.iter_mut().zip(run(records, v)?) {
            b.time = b.time.min(s.time);
        }
    }
    Ok(best)
}

fn us(s: f64) -> String {
    format!("{:.0}", s * 1e6)
}

fn main() -> ExitCode {
    match real_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-qp-bench: {e}");
            ExitCode::from(2)
        }
    }
}

fn real_main() -> Result<(), String> {
    let args = <Args as clap::Parser>::parse();
    let text = std::fs::read_to_string(&args.wbc).map_err(|e| format!("{}: {e}", args.wbc))?;
    let wbc: WbcFile = toml::from_str(&text).map_err(|e| format!("{}: {e}", args.wbc))?;
    let base = wbc.solver.clarabel_builder();
    // The formulation: the configured one for the "configured" row and a plain run, the full
    // QP for the other sweep rows unless they ask for the condensed one.
    let configured = format!("condense={}", wbc.solver.condensed);
    let records = read_file(args.file.as_ref())?;
    if records.is_empty() {
        return Err(format!("{}: no records", args.file));
    }
    let controller: Vec<Option<Vec<f64>>> = records.iter().map(|r| r.x.clone()).collect();
    let mut variants = vec![];
    if args.sweep {
        for (i, (name, spec)) in SWEEP.iter().enumerate() {
            let form = if i == 0 {
                configured.as_str()
            } else {
                "condense=false"
            };
            let spec = format!("{form},{},{spec}", args.set);
            variants.push(variant(name, &base, &spec)?);
        }
    } else {
        variants.push(variant(
            if args.set.is_empty() {
                "configured"
            } else {
                &args.set
            },
            &base,
            &format!("{configured},{}", args.set),
        )?);
    }
    for (n, s) in &args.extra {
        variants.push(variant(n, &base, s)?);
    }
    let online = {
        let mut t: Vec<f64> = records.iter().map(|r| r.solve_time).collect();
        t.sort_by(f64::total_cmp);
        (
            artemis_qp_bench::quantile(&t, 0.5),
            artemis_qp_bench::quantile(&t, 0.99),
            t[t.len() - 1],
        )
    };
    println!(
        "{} QPs from {} (robot time {:.3}–{:.3} s); solved online in median {} / p99 {} / max {} µs",
        records.len(),
        args.file,
        records[0].t,
        records[records.len() - 1].t,
        us(online.0),
        us(online.1),
        us(online.2)
    );
    println!(
        "time = fastest of {} pass(es) per QP; accuracy against the controller's solutions in the file\n",
        args.repeat
    );
    println!(
        "| variant | median µs | p99 µs | max µs | iterations median / max | status | max Δq̈ | max Δf N | max Δτ N·m | max cost excess (rel.) | dynamics residual | bound violation | bitwise = controller |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut first: Option<(Vec<Solve>, String)> = None;
    for v in &variants {
        let solves = match bench(&records, v, args.repeat as usize) {
            Ok(s) => s,
            Err(e) => {
                println!("| {} | failed: {e} ||||||||||||", v.name);
                continue;
            }
        };
        let t = timing(&solves);
        let a = accuracy(&records, &solves, &controller);
        let status: Vec<String> = t.status.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let dev = |k: &str| format!("{:.1e}", a.max_dev.get(k).copied().unwrap_or(f64::NAN));
        println!(
            "| {} | {} | {} | {} | {} / {} | {} | {} | {} | {} | {:.1e} | {:.1e} | {:.1e} | {}/{} |",
            v.name,
            us(t.median),
            us(t.p99),
            us(t.max),
            t.iter_median,
            t.iter_max,
            status.join(", "),
            dev("qdd"),
            dev("f"),
            dev("tau"),
            a.cost_excess,
            a.eq_residual,
            a.bound_violation.max(0.0),
            a.bitwise_equal,
            a.compared
        );
        if first.is_none() {
            first = Some((solves, v.name.clone()));
        }
    }
    if let (Some(path), Some((solves, name))) = (&args.json, first) {
        let t = timing(&solves);
        let a = accuracy(&records, &solves, &controller);
        let out =
            serde_json::json!({"variant": name, "timing": t, "accuracy": a, "solves": solves});
        std::fs::write(
            path,
            serde_json::to_string(&out).map_err(|e| e.to_string())?,
        )
        .map_err(|e| format!("{path}: {e}"))?;
    }
    Ok(())
}
