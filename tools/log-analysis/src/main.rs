//! `artemis-analyze`: the Chapter 4 measures of an artemis-logger MCAP file.
//!
//! Usage: `artemis-analyze LOG.mcap [--out DIR] [--from S] [--to S] [--signed-power]
//! [--cot-window S] [--v-min V] [--contact-force N]` prints the summary table and writes `DIR/series.csv` (and PNG plots);
//! `artemis-analyze recover IN.mcap OUT.mcap` rewrites a log cut short by SIGKILL.

use artemis_log_analysis::{Options, analyze, extract};
use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage: artemis-analyze LOG.mcap [--out DIR] [--from S] [--to S] [--signed-power] [--cot-window S] [--v-min V] [--contact-force N] [--urdf PATH]\n       artemis-analyze recover IN.mcap OUT.mcap";

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("recover") {
        let [_, input, output] = &args[..] else {
            return Err(format!("recover needs IN and OUT\n{USAGE}"));
        };
        let log =
            artemis_log::recover(input.as_ref(), output.as_ref()).map_err(|e| e.to_string())?;
        eprintln!(
            "recovered {} messages in {} complete chunks from {input} into {output}{}",
            log.messages.len(),
            log.chunks,
            log.truncated
                .map_or(String::new(), |t| format!(" (input ended: {t})"))
        );
        return Ok(());
    }
    let mut input = None;
    let mut out = None;
    let mut urdf = None;
    let mut o = Options::default();
    let (mut from, mut to) = (0.0, f64::INFINITY);
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        let mut value = |n: &str| it.next().ok_or_else(|| format!("{n} needs a value"));
        let num = |n: &str, v: String| {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| format!("{n} {v:?}: expected a non-negative number"))
        };
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(value("--out")?)),
            "--urdf" => urdf = Some(PathBuf::from(value("--urdf")?)),
            "--from" => from = num("--from", value("--from")?)?,
            "--to" => to = num("--to", value("--to")?)?,
            "--signed-power" => o.signed_power = true,
            "--cot-window" => o.cot_window = num("--cot-window", value("--cot-window")?)?,
            "--v-min" => o.v_min = num("--v-min", value("--v-min")?)?,
            "--contact-force" => {
                o.contact_force = num("--contact-force", value("--contact-force")?)?
            }
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(());
            }
            s if s.starts_with('-') => return Err(format!("unknown option {s:?}\n{USAGE}")),
            s => input = Some(PathBuf::from(s)),
        }
    }
    let input = input.ok_or_else(|| USAGE.to_string())?;
    let log = artemis_log::read::read_file(&input).map_err(|e| e.to_string())?;
    if let Some(t) = &log.truncated {
        eprintln!(
            "warning: {} is incomplete ({t}); analysing the {} complete chunks",
            input.display(),
            log.chunks
        );
    }
    let model = match urdf {
        Some(p) => artemis_model::Model::from_urdf_file(&p),
        None => artemis_model::load_default(),
    }
    .map_err(|e| e.to_string())?;
    if from >= to {
        return Err(format!("--from {from} must be before --to {to}"));
    }
    let mut run = extract(&log).map_err(|e| e.to_string())?;
    if from > 0.0 || to.is_finite() {
        run = run.window(from, to);
        if run.ticks.is_empty() {
            return Err(format!(
                "no joint states between {from} s and {to} s of robot time in {}",
                input.display()
            ));
        }
    }
    let report = analyze(&run, &model, &o).map_err(|e| e.to_string())?;
    say(&report.table());
    if let Some(dir) = out {
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let csv = dir.join("series.csv");
        std::fs::write(&csv, report.csv()).map_err(|e| format!("{}: {e}", csv.display()))?;
        say(&format!("wrote {}\n", csv.display()));
        if !artemis_log_analysis::plot::text_available() {
            eprintln!(
                "warning: no TrueType font found (set ARTEMIS_PLOT_FONT); plots have no text"
            );
        }
        for p in artemis_log_analysis::plot::write_all(&report, &dir)? {
            say(&format!("wrote {}\n", p.display()));
        }
    }
    Ok(())
}

/// Writes to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn say(s: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(s.as_bytes());
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-analyze: {e}");
            ExitCode::FAILURE
        }
    }
}
