//! `artemis-box-sweep`: blind walking across box fields (Figure 4.8) in lockstep, over scene
//! seeds and box heights, one line per run and the share that crossed. Each run is what the
//! lockstep test `walks_blind_across_the_box_field` does (`artemis_integration::crossing`),
//! on its own stack in its own process; `--jobs` runs several at once.
//!
//! ```text
//! artemis-box-sweep --scene boxes-low --heights 0.02,0.03 --seeds 1-16 --jobs 2
//! ```

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::Duration;

use artemis_integration::crossing::{self, Course};
use artemis_integration::stepping::ONE_STACK;

/// Blind box-field crossings in lockstep, over scene seeds and box heights.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-box-sweep", version, args_override_self = true)]
struct Args {
    /// Base scene: a name in config/scenes/ or a file. Its [[random_boxes]] fields are varied.
    #[arg(long, value_name = "NAME_OR_FILE", default_value = "boxes-low")]
    scene: String,
    /// Scene seeds: a range A-B or a list A,B,C (default: the scene's own seed).
    #[arg(long, value_name = "SEEDS", value_parser = parse_seeds)]
    seeds: Option<Seeds>,
    /// Box heights MIN,MAX in m, 0 < MIN <= MAX <= 0.2 (default: the scene's).
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_heights)]
    heights: Option<[f64; 2]>,
    /// Runs per seed (when a command takes effect varies by a tick or two, and can flip a run).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    runs: u32,
    /// Runs at a time, each a lockstep stack in its own process.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=16))]
    jobs: u32,
    /// Forward speed after 2 s in place, m/s (0 < VX <= 1).
    #[arg(long, value_name = "M_PER_S", default_value_t = 0.2, value_parser = parse_speed, allow_negative_numbers = true)]
    vx: f64,
    /// End of each run, s after WALK began (5 to 600).
    #[arg(long, value_name = "S", default_value_t = 30.0, value_parser = parse_seconds, allow_negative_numbers = true)]
    seconds: f64,
    /// Write each run's MCAP log (the logger attached before the controller, as in the
    /// `sim-logged` profile) to DIR/seed-S-run-R.mcap, for `artemis-analyze` and Foxglove.
    #[arg(long, value_name = "DIR")]
    logs: Option<PathBuf>,
    /// Internal: the MCAP file of --one.
    #[arg(long, hide = true, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Internal: walk this scene file once and print the result as one JSON line.
    #[arg(long, hide = true, value_name = "FILE")]
    one: Option<PathBuf>,
    /// Internal: the stack's name for --one.
    #[arg(long, hide = true, default_value = "boxsweep")]
    tag: String,
}

/// A list of scene seeds.
#[derive(Debug, Clone)]
struct Seeds(Vec<u64>);

fn parse_seeds(s: &str) -> Result<Seeds, String> {
    let bad = || format!("`{s}`: give a range A-B or a list A,B,C of seeds (integers >= 0)");
    let num = |x: &str| x.trim().parse::<u64>().map_err(|_| bad());
    let seeds = if let Some((a, b)) = s.split_once('-') {
        let (a, b) = (num(a)?, num(b)?);
        if b < a || b - a >= 1000 {
            return Err(format!(
                "`{s}`: a range A-B needs A <= B and at most 1000 seeds"
            ));
        }
        (a..=b).collect()
    } else {
        s.split(',').map(num).collect::<Result<Vec<_>, _>>()?
    };
    Ok(Seeds(seeds))
}

fn parse_heights(s: &str) -> Result<[f64; 2], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{s}`: give MIN,MAX in m, e.g. 0.02,0.03"))?;
    match v[..] {
        [lo, hi] if lo > 0.0 && lo <= hi && hi <= 0.2 => Ok([lo, hi]),
        _ => Err(format!(
            "`{s}`: need two heights with 0 < MIN <= MAX <= 0.2 m"
        )),
    }
}

fn parse_speed(s: &str) -> Result<f64, String> {
    s.parse()
        .ok()
        .filter(|v: &f64| *v > 0.0 && *v <= 1.0)
        .ok_or_else(|| "must be a speed in (0, 1] m/s".into())
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    s.parse()
        .ok()
        .filter(|v: &f64| (5.0..=600.0).contains(v))
        .ok_or_else(|| "must be a time in [5, 600] s".into())
}

fn course(args: &Args, scene: &Path) -> Course {
    Course {
        vx: args.vx,
        seconds: args.seconds,
        ..Course::box_field(&scene.display().to_string())
    }
}

/// `--one`: walk once, print the result as JSON.
fn one(args: &Args, scene: &Path) -> ExitCode {
    let _one = ONE_STACK.lock().unwrap_or_else(|e| e.into_inner());
    let course = course(args, scene);
    let mut r = match &args.log {
        Some(file) => match crossing::start_logged(&args.tag, &course, file) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("artemis-box-sweep: {e}");
                return ExitCode::FAILURE;
            }
        },
        None => crossing::start(&args.tag, &course),
    };
    let run = crossing::walk_across(&mut r, &course);
    if args.log.is_some()
        && let Err(e) = r.s.stop_logger()
    {
        eprintln!("artemis-box-sweep: {e}");
        return ExitCode::FAILURE;
    }
    let verdict = run.verdict(&course);
    let line = serde_json::json!({
        "crossed": verdict.is_ok(),
        "why": verdict.err(),
        "end": run.end,
        "widest_y": run.widest_y,
    });
    println!("{line}");
    ExitCode::SUCCESS
}

/// One run of the sweep.
struct Job {
    seed: Option<u64>,
    run: u32,
    scene: PathBuf,
}

impl Job {
    /// Its seed as printed: the number, or `scene` for the scene's own.
    fn seed_label(&self) -> String {
        self.seed.map_or("scene".into(), |s| s.to_string())
    }

    /// Its log under `--logs`.
    fn log(&self, dir: &Path) -> PathBuf {
        dir.join(format!("seed-{}-run-{}.mcap", self.seed_label(), self.run))
    }
}

fn spawn(args: &Args, job: &Job, k: usize, dir: &Path) -> std::io::Result<Child> {
    let exe = std::env::current_exe()?;
    let err = std::fs::File::create(dir.join(format!("run-{k}.log")))?;
    let mut cmd = Command::new(exe);
    if let Some(logs) = &args.logs {
        cmd.arg("--log").arg(job.log(logs));
    }
    cmd.arg("--one")
        .arg(&job.scene)
        .args(["--tag", &format!("boxsweep{}r{k}", std::process::id())])
        .args(["--vx", &args.vx.to_string()])
        .args(["--seconds", &args.seconds.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(err)
        .spawn()
}

/// The child's result line, or why there is none.
fn result(child: Child, k: usize, dir: &Path) -> Result<serde_json::Value, String> {
    let out = child.wait_with_output().map_err(|e| e.to_string())?;
    let text = String::from_utf8_lossy(&out.stdout);
    let log = || {
        let l = std::fs::read_to_string(dir.join(format!("run-{k}.log"))).unwrap_or_default();
        failure_summary(&l)
    };
    if !out.status.success() {
        return Err(format!("the run failed ({}): {}", out.status, log()));
    }
    serde_json::from_str(text.trim()).map_err(|e| format!("unreadable result ({e}): {}", log()))
}

/// What a failed run's stderr says: the panic message (which carries the process logs, e.g. a
/// controller that refused its configuration) and where the logs were kept, without the
/// backtrace; the last lines when there is no panic.
fn failure_summary(stderr: &str) -> String {
    let lines: Vec<&str> = stderr.lines().collect();
    let mut out: Vec<&str> = match lines.iter().position(|l| l.contains("panicked at")) {
        Some(p) => lines[p + 1..]
            .iter()
            .take_while(|l| !l.starts_with("stack backtrace") && !l.starts_with("note: "))
            .filter(|l| !l.trim().is_empty())
            .copied()
            .collect(),
        None => lines.iter().rev().take(5).rev().copied().collect(),
    };
    if let Some(kept) = lines.iter().find(|l| l.starts_with("process logs kept in"))
        && !out.contains(kept)
    {
        out.push(kept);
    }
    out.join(" | ")
}

fn main() -> ExitCode {
    let args: Args = clap::Parser::parse();
    if let Some(file) = &args.one {
        return one(&args, file);
    }
    let base = crossing::scene_path(&args.scene);
    let text = match std::fs::read_to_string(&base) {
        Ok(t) => t,
        Err(e) => {
            eprintln!(
                "artemis-box-sweep: --scene {}: cannot read {}: {e}",
                args.scene,
                base.display()
            );
            return ExitCode::FAILURE;
        }
    };
    if let Some(logs) = &args.logs
        && let Err(e) = std::fs::create_dir_all(logs)
    {
        eprintln!("artemis-box-sweep: --logs {}: {e}", logs.display());
        return ExitCode::FAILURE;
    }
    let dir = match tempfile::tempdir() {
        Ok(d) => d,
        Err(e) => {
            eprintln!("artemis-box-sweep: no temporary directory: {e}");
            return ExitCode::FAILURE;
        }
    };
    let seeds: Vec<Option<u64>> = match &args.seeds {
        Some(Seeds(s)) => s.iter().copied().map(Some).collect(),
        None => vec![None],
    };
    let mut jobs = VecDeque::new();
    for seed in &seeds {
        // Nothing to vary: the scene as it is.
        let scene = if seed.is_none() && args.heights.is_none() {
            base.clone()
        } else {
            let variant = match crossing::scene_variant(&text, &args.scene, *seed, args.heights) {
                Ok(v) => v,
                Err(e) => {
                    eprintln!("artemis-box-sweep: --scene {}: {e}", args.scene);
                    return ExitCode::FAILURE;
                }
            };
            let name = seed.map_or("base".into(), |s| s.to_string());
            let scene = dir.path().join(format!("sweep-seed-{name}.toml"));
            if let Err(e) = std::fs::write(&scene, variant) {
                eprintln!("artemis-box-sweep: cannot write {}: {e}", scene.display());
                return ExitCode::FAILURE;
            }
            scene
        };
        for run in 1..=args.runs {
            jobs.push_back(Job {
                seed: *seed,
                run,
                scene: scene.clone(),
            });
        }
    }
    let heights = args.heights.map_or("the scene's heights".into(), |[a, b]| {
        format!("boxes {a}-{b} m")
    });
    println!(
        "box sweep: {} ({heights}), {} run(s), {} m/s for {} s",
        args.scene,
        jobs.len(),
        args.vx,
        args.seconds
    );
    let total = jobs.len();
    let (mut crossed, mut errors, mut k) = (0, 0, 0);
    let mut running: Vec<(Job, usize, Child)> = Vec::new();
    while !jobs.is_empty() || !running.is_empty() {
        while running.len() < args.jobs as usize {
            let Some(job) = jobs.pop_front() else { break };
            k += 1;
            match spawn(&args, &job, k, dir.path()) {
                Ok(c) => running.push((job, k, c)),
                Err(e) => {
                    eprintln!("artemis-box-sweep: cannot start a run: {e}");
                    return ExitCode::FAILURE;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut i = 0;
        while i < running.len() {
            if !matches!(running[i].2.try_wait(), Ok(Some(_))) {
                i += 1;
                continue;
            }
            let (job, k, child) = running.swap_remove(i);
            let seed = job.seed_label();
            let log = args.logs.as_ref().map_or(String::new(), |d| {
                format!(" (log {})", job.log(d).display())
            });
            let head = format!("seed {seed:>5} run {:>3}{log}:", job.run);
            match result(child, k, dir.path()) {
                Ok(v) if v["crossed"] == true => {
                    crossed += 1;
                    println!(
                        "{head} crossed, pelvis at x {:.2} m, |y| up to {:.2} m",
                        v["end"][0].as_f64().unwrap_or(f64::NAN),
                        v["widest_y"].as_f64().unwrap_or(f64::NAN)
                    );
                }
                Ok(v) => println!("{head} FAILED {}", v["why"].as_str().unwrap_or("?")),
                Err(e) => {
                    errors += 1;
                    println!("{head} ERROR {e}");
                }
            }
        }
    }
    println!(
        "crossed {crossed} of {total}{}",
        if errors > 0 {
            format!(" ({errors} runs did not finish)")
        } else {
            String::new()
        }
    );
    if errors > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

#[cfg(test)]
mod tests {
    use super::failure_summary;

    #[test]
    fn a_failed_run_is_summarised_by_its_panic_message_not_its_backtrace() {
        let stderr = "thread 'main' panicked at tests/src/stepping.rs:80:17:\n\
            never reached Walk: artemis-controller: config/controller.toml: walk.x: 1.5 must be in [0, 1]\n\
            \n\
            stack backtrace:\n   0: rust_begin_unwind\n   8: core::ops::function::FnOnce::call_once\n\
            note: Some details are omitted\n\
            process logs kept in /tmp/artemis-it-x\n";
        assert_eq!(
            failure_summary(stderr),
            "never reached Walk: artemis-controller: config/controller.toml: walk.x: 1.5 must be in [0, 1] | process logs kept in /tmp/artemis-it-x"
        );
        assert_eq!(failure_summary("a\nb\nc\nd\ne\nf\n"), "b | c | d | e | f");
    }
}
