//! `artemis-analyze`: the Chapter 4 measures of an artemis-logger MCAP file.
//!
//! Usage: `artemis-analyze LOG.mcap [--out DIR] [--from S] [--to S] [--signed-power]
//! [--cot-window S] [--v-min V] [--contact-force N]` prints the summary table and writes `DIR/series.csv` (and PNG plots);
//! `artemis-analyze recover IN.mcap OUT.mcap` rewrites a log cut short by SIGKILL;
//! `artemis-analyze render LOG.mcap --output OUT.{mp4,gif,png}` draws the run (video, or a
//! contact sheet with `--sheet N`);
//! `artemis-analyze clearance LOG.mcap [--from S] [--to S] [--below M] [--top N] [--every N]
//! [--margin M] [--config FILE] [--urdf PATH] [--shapes PATH]` lists the self-collision pairs
//! that came closest, by the safety suite's own check.

use artemis_log_analysis::clearance::{self, ClearanceOptions};
use artemis_log_analysis::render::{self, BaseChoice, Camera, RenderOptions};
use artemis_log_analysis::{Options, analyze, extract};
use std::path::PathBuf;
use std::process::ExitCode;

/// The Chapter 4 measures of an artemis-logger MCAP file: prints the summary table and, with
/// `--out`, writes `DIR/series.csv` and PNG plots. `artemis-analyze recover IN OUT` rewrites a
/// log cut short by SIGKILL; `artemis-analyze render LOG --output OUT` draws it as a video or a
/// contact sheet; `artemis-analyze clearance LOG` lists the closest self-collision pairs.
#[derive(clap::Parser, Debug)]
#[command(
    name = "artemis-analyze",
    version,
    args_override_self = true,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Args {
    /// The log to analyse (MCAP, from artemis-logger).
    #[arg(value_name = "LOG.mcap", required = true)]
    input: Option<PathBuf>,
    /// Write `series.csv` and the PNG plots into this folder (created if missing).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Analyse from this robot time on, s (default: the start).
    #[arg(long, value_name = "S", default_value_t = 0.0, value_parser = non_negative, allow_negative_numbers = true)]
    from: f64,
    /// Analyse up to this robot time, s (default: the end).
    #[arg(long, value_name = "S", value_parser = non_negative, allow_negative_numbers = true)]
    to: Option<f64>,
    /// Signed power `Σ τω` instead of `Σ |τω|` in the cost of transport (Eq. 4.2).
    #[arg(long)]
    signed_power: bool,
    /// Cost-of-transport averaging window, s.
    #[arg(long, value_name = "S", default_value_t = Options::default().cot_window, value_parser = non_negative, allow_negative_numbers = true)]
    cot_window: f64,
    /// Speed below which the cost of transport is undefined, m/s.
    #[arg(long, value_name = "V", default_value_t = Options::default().v_min, value_parser = non_negative, allow_negative_numbers = true)]
    v_min: f64,
    /// Toe + heel force above which a foot counts as in contact, N.
    #[arg(long, value_name = "N", default_value_t = Options::default().contact_force, value_parser = non_negative, allow_negative_numbers = true)]
    contact_force: f64,
    /// Robot model (default: the repository's `models/artemis.urdf`).
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Rewrite a log cut short by SIGKILL: keeps every complete chunk, adds summary and footer.
    Recover {
        /// The damaged log.
        #[arg(value_name = "IN.mcap")]
        input: PathBuf,
        /// Where to write the repaired log.
        #[arg(value_name = "OUT.mcap")]
        output: PathBuf,
    },
    /// Draw the run: a video (MP4 or GIF by extension) or, with --sheet N, a PNG contact sheet.
    /// The model is posed from the measured joint angles and the base pose (kinematics only).
    Render(RenderArgs),
    /// The self-collision pairs that came closest over the run: distances from the safety
    /// suite's own check (its pairs, shapes and margin), one row per pair, closest first.
    Clearance(ClearanceArgs),
}

#[derive(clap::Args, Debug)]
#[command(args_override_self = true)]
struct ClearanceArgs {
    /// The log to check (MCAP, from artemis-logger).
    #[arg(value_name = "LOG.mcap")]
    input: PathBuf,
    /// From this robot time, s [default: the log's start].
    #[arg(long, value_name = "S", value_parser = non_negative, allow_negative_numbers = true)]
    from: Option<f64>,
    /// Up to this robot time, s [default: the log's end].
    #[arg(long, value_name = "S", value_parser = non_negative, allow_negative_numbers = true)]
    to: Option<f64>,
    /// List only pairs whose closest approach is under this distance, m.
    #[arg(long, value_name = "M", default_value_t = 0.05, value_parser = finite, allow_negative_numbers = true)]
    below: f64,
    /// List at most this many pairs.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..), allow_negative_numbers = true)]
    top: u32,
    /// Check every Nth joint state only (faster on long logs; the closest approach may be missed
    /// by up to N - 1 ticks).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..), allow_negative_numbers = true)]
    every: u32,
    /// Count the time under this distance, m [default: `collision.margin` of the config].
    #[arg(long, value_name = "M", value_parser = non_negative, allow_negative_numbers = true)]
    margin: Option<f64>,
    /// Safety configuration: shape file and margin [default: the repository's
    /// config/safety.toml].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Robot model [default: the repository's models/artemis.urdf].
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    /// Collision shapes [default: `[collision] shapes` of the config, looked up beside the URDF
    /// as safety does].
    #[arg(long, value_name = "PATH")]
    shapes: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
#[command(args_override_self = true)]
struct RenderArgs {
    /// The log to draw (MCAP, from artemis-logger).
    #[arg(value_name = "LOG.mcap")]
    input: PathBuf,
    /// Output file: .mp4 or .gif (a video), or .png with --sheet.
    #[arg(long, short, value_name = "FILE")]
    output: PathBuf,
    /// From this robot time, s [default: the log's start].
    #[arg(long, value_name = "S", value_parser = non_negative, allow_negative_numbers = true)]
    from: Option<f64>,
    /// Up to this robot time, s [default: the log's end].
    #[arg(long, value_name = "S", value_parser = non_negative, allow_negative_numbers = true)]
    to: Option<f64>,
    /// Frames per second of robot time (video).
    #[arg(long, value_name = "FPS", default_value_t = 30.0, value_parser = fps)]
    fps: f64,
    /// Image (or tile) size, px.
    #[arg(long, value_name = "WxH", default_value = "640x480", value_parser = size)]
    size: (usize, usize),
    /// Camera: follow (tracks the pelvis, turns with it), side, front (track it, world-fixed
    /// view) or fixed (still).
    #[arg(long, value_enum, default_value_t = Camera::Follow)]
    camera: Camera,
    /// Base pose: auto (ground truth in a sim log, else the estimate), truth or estimate.
    #[arg(long, value_enum, default_value_t = BaseChoice::Auto)]
    base: BaseChoice,
    /// Write one PNG with N frames spread over the window in a grid, times under them.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=400))]
    sheet: Option<u16>,
    /// No overlays (force arrows, footstep, CoM target, push, text).
    #[arg(long)]
    no_overlays: bool,
    /// MuJoCo model [default: the repository's models/artemis.xml].
    #[arg(long, value_name = "PATH")]
    mjcf: Option<PathBuf>,
}

/// Frames per second in (0, 1000].
fn fps(v: &str) -> Result<f64, String> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x > 0.0 && *x <= 1000.0)
        .ok_or_else(|| "expected frames per second in (0, 1000]".into())
}

/// `WxH`, each 16..=4096 px.
fn size(v: &str) -> Result<(usize, usize), String> {
    let bad =
        || format!("expected WIDTHxHEIGHT in pixels (16 to 4096 each), e.g. 640x480, not `{v}`");
    let (w, h) = v.split_once(['x', 'X']).ok_or_else(bad)?;
    let n = |s: &str| {
        s.trim()
            .parse::<usize>()
            .ok()
            .filter(|x| (16..=4096).contains(x))
    };
    Ok((n(w).ok_or_else(bad)?, n(h).ok_or_else(bad)?))
}

fn render(a: RenderArgs) -> Result<(), String> {
    render::stop_on_signals();
    let log = artemis_log::read::read_file(&a.input).map_err(|e| e.to_string())?;
    if let Some(t) = &log.truncated {
        eprintln!(
            "warning: {} is incomplete ({t}); drawing the {} complete chunks",
            a.input.display(),
            log.chunks
        );
    }
    let mut o = RenderOptions {
        from: a.from,
        to: a.to,
        fps: a.fps,
        width: a.size.0,
        height: a.size.1,
        camera: a.camera,
        base: a.base,
        overlays: !a.no_overlays,
        ..RenderOptions::default()
    };
    if let Some(m) = a.mjcf {
        o.mjcf = m;
    }
    let in_log = |e: render::RenderError| format!("{}: {e}", a.input.display());
    let s = match a.sheet {
        Some(n) => render::render_sheet(&log, &o, n as usize, &a.output),
        None => render::render_video(&log, &o, &a.output),
    }
    .map_err(in_log)?;
    say(&format!(
        "wrote {} ({} {} over {:.3}–{:.3} s of robot time, base {:?}; drawn in {:.1} s, {:.1} frames/s)\n",
        a.output.display(),
        s.frames,
        if a.sheet.is_some() { "tiles" } else { "frames" },
        s.window.0,
        s.window.1,
        s.base,
        s.seconds,
        s.frames as f64 / s.seconds.max(1e-9),
    ));
    Ok(())
}

/// A finite number.
fn finite(v: &str) -> Result<f64, String> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| "expected a finite number".into())
}

fn clearance(a: ClearanceArgs) -> Result<(), String> {
    let urdf = a
        .urdf
        .unwrap_or_else(|| artemis_model::default_models_dir().join("artemis.urdf"));
    let config = a.config.unwrap_or_else(clearance::default_config);
    // The model first: a bad path fails before a long log is read.
    let mut safety = clearance::load_check(&config, &urdf, a.shapes.as_deref())?;
    let log = artemis_log::read::read_file(&a.input).map_err(|e| e.to_string())?;
    if let Some(t) = &log.truncated {
        eprintln!(
            "warning: {} is incomplete ({t}); checking the {} complete chunks",
            a.input.display(),
            log.chunks
        );
    }
    let in_log = |e: &dyn std::fmt::Display| format!("{}: {e}", a.input.display());
    let run = extract(&log).map_err(|e| in_log(&e))?;
    let o = ClearanceOptions {
        from: a.from.unwrap_or(0.0),
        to: a.to.unwrap_or(f64::INFINITY),
        every: a.every as usize,
        margin: a.margin.unwrap_or(safety.margin),
    };
    let c = clearance::clearance(&run, &mut safety.check, &o).map_err(|e| in_log(&e))?;
    say(&c.table(a.below, a.top as usize));
    Ok(())
}

/// A finite number ≥ 0.
fn non_negative(v: &str) -> Result<f64, String> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x >= 0.0)
        .ok_or_else(|| "expected a non-negative number".into())
}

fn run(args: Args) -> Result<(), String> {
    if let Some(Command::Render(a)) = args.command {
        return render(a);
    }
    if let Some(Command::Clearance(a)) = args.command {
        return clearance(a);
    }
    if let Some(Command::Recover { input, output }) = &args.command {
        let log = artemis_log::recover(input, output).map_err(|e| e.to_string())?;
        eprintln!(
            "recovered {} messages in {} complete chunks from {} into {}{}",
            log.messages.len(),
            log.chunks,
            input.display(),
            output.display(),
            log.truncated
                .map_or(String::new(), |t| format!(" (input ended: {t})"))
        );
        return Ok(());
    }
    let Some(input) = args.input else {
        unreachable!("clap requires LOG.mcap without a subcommand")
    };
    let (out, urdf) = (args.out, args.urdf);
    let o = Options {
        signed_power: args.signed_power,
        cot_window: args.cot_window,
        v_min: args.v_min,
        contact_force: args.contact_force,
        ..Options::default()
    };
    let (from, to) = (args.from, args.to.unwrap_or(f64::INFINITY));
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
    let args = <Args as clap::Parser>::parse();
    let window = match &args.command {
        Some(Command::Render(RenderArgs { from, to, .. }))
        | Some(Command::Clearance(ClearanceArgs { from, to, .. })) => (*from, *to),
        _ => (None, None),
    };
    if let (Some(from), Some(to)) = window
        && from >= to
    {
        <Args as clap::CommandFactory>::command()
            .error(
                clap::error::ErrorKind::ValueValidation,
                format!("--from {from} must be before --to {to}"),
            )
            .exit();
    }
    if let Some(to) = args.to
        && args.from >= to
    {
        <Args as clap::CommandFactory>::command()
            .error(
                clap::error::ErrorKind::ValueValidation,
                format!("--from {} must be before --to {to}", args.from),
            )
            .exit();
    }
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-analyze: {e}");
            ExitCode::FAILURE
        }
    }
}
