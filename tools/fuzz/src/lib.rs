//! # artemis-fuzz
//!
//! Fuzzing on the stable toolchain (cargo-fuzz needs nightly). Each [`Target`] generates
//! inputs from a seeded [`Rng`] — mostly mutations of valid seeds (real config files, frames
//! built by the codecs' own encoders, well-formed message sequences), some raw bytes — and
//! runs one under [`std::panic::catch_unwind`]. A target also checks a property where one
//! exists (a parser never returns a frame whose checksum is wrong, a loader's error names its
//! file, a controller command is finite and within limits). The first failure stops the run
//! with the target, seed and iteration, and the input is written to a file that
//! `artemis-fuzz TARGET --replay FILE` runs again.
//!
//! Input `i` of a run seeded `s` depends only on `(s, i)`, so a run is reproducible on any
//! machine; no state carries from one input to the next.

pub mod mutate;
pub mod rng;
pub mod targets;

use std::cell::RefCell;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub use rng::Rng;

/// One fuzz target.
pub trait Target {
    /// Its name on the command line.
    fn name(&self) -> &'static str;
    /// One line on what it feeds and what it checks.
    fn describe(&self) -> &'static str;
    /// Writes one generated input into `out` (cleared by the caller).
    fn generate(&mut self, rng: &mut Rng, out: &mut Vec<u8>);
    /// Runs one input. `Err` is a violated property; a panic is caught by the runner.
    fn run(&mut self, input: &[u8]) -> Result<(), String>;
    /// Counters worth reporting beyond the input count (e.g. controller ticks run).
    fn stats(&self) -> Option<String> {
        None
    }
}

/// Every target, built once (seeds and models are loaded here) from the repository at `root`.
pub fn all_targets(root: &Path) -> Result<Vec<Box<dyn Target>>, String> {
    targets::all(root)
}

/// The names of every target, in `--list` order.
pub const TARGET_NAMES: &[&str] = targets::NAMES;

/// Builds the one target called `name`.
pub fn target(root: &Path, name: &str) -> Result<Box<dyn Target>, String> {
    targets::by_name(root, name)
}

/// How one input failed.
#[derive(Debug, Clone, PartialEq)]
pub enum FailureKind {
    /// It panicked; the panic message and location.
    Panic(String),
    /// A property did not hold.
    Property(String),
}

/// A failing input.
#[derive(Debug, Clone)]
pub struct Failure {
    /// The target.
    pub target: &'static str,
    /// The run's seed.
    pub seed: u64,
    /// The iteration that failed.
    pub iteration: u64,
    /// What went wrong.
    pub kind: FailureKind,
    /// The input.
    pub input: Vec<u8>,
    /// Where the input was written, if a directory was given.
    pub file: Option<PathBuf>,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (what, msg) = match &self.kind {
            FailureKind::Panic(m) => ("panicked", m),
            FailureKind::Property(m) => ("violated a property", m),
        };
        write!(
            f,
            "target {} {what} at seed {} iteration {}: {msg}",
            self.target, self.seed, self.iteration
        )?;
        if let Some(p) = &self.file {
            write!(
                f,
                " (input: {}; reproduce: artemis-fuzz {} --replay {})",
                p.display(),
                self.target,
                p.display()
            )?;
        }
        Ok(())
    }
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct Report {
    /// The target.
    pub target: &'static str,
    /// Inputs run (including a failing one).
    pub inputs: u64,
    /// Bytes of input run.
    pub bytes: u64,
    /// Wall time.
    pub elapsed: Duration,
    /// The first failure, which ended the run.
    pub failure: Option<Failure>,
}

impl Report {
    /// Inputs per second.
    pub fn rate(&self) -> f64 {
        self.inputs as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }
}

thread_local! {
    /// Set while an input runs: the panic hook stores the message here instead of printing.
    static CAPTURE: RefCell<Option<Option<String>>> = const { RefCell::new(None) };
}

/// Installs (once) a panic hook that, on a thread running a fuzz input, records the message
/// instead of printing it; other threads keep the default hook (tests running alongside).
fn install_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let prev = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            let captured = CAPTURE.with(|c| {
                let mut c = c.borrow_mut();
                match c.as_mut() {
                    Some(slot) => {
                        let loc = info
                            .location()
                            .map(|l| format!(" at {}:{}", l.file(), l.line()))
                            .unwrap_or_default();
                        let msg = info
                            .payload()
                            .downcast_ref::<&str>()
                            .map(|s| s.to_string())
                            .or_else(|| info.payload().downcast_ref::<String>().cloned())
                            .unwrap_or_else(|| "(non-string panic payload)".into());
                        *slot = Some(format!("{msg}{loc}"));
                        true
                    }
                    None => false,
                }
            });
            if !captured {
                prev(info);
            }
        }));
    });
}

/// Runs `input` on `target`, catching a panic.
pub fn run_one(target: &mut dyn Target, input: &[u8]) -> Result<(), FailureKind> {
    install_hook();
    CAPTURE.with(|c| *c.borrow_mut() = Some(None));
    let r = panic::catch_unwind(AssertUnwindSafe(|| target.run(input)));
    let msg = CAPTURE.with(|c| c.borrow_mut().take().flatten());
    match r {
        Ok(Ok(())) => Ok(()),
        Ok(Err(m)) => Err(FailureKind::Property(m)),
        Err(_) => Err(FailureKind::Panic(
            msg.unwrap_or_else(|| "panic without a message".into()),
        )),
    }
}

/// Options of a run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The seed.
    pub seed: u64,
    /// How many inputs.
    pub iterations: u64,
    /// Stop after this long, whatever `iterations` says.
    pub max_time: Option<Duration>,
    /// Where a failing input is written.
    pub crash_dir: Option<PathBuf>,
    /// Called every `progress_every` inputs with the count so far.
    pub progress_every: u64,
}

/// Runs `options.iterations` generated inputs; stops at the first failure.
pub fn fuzz(
    target: &mut dyn Target,
    options: &RunOptions,
    mut progress: impl FnMut(u64, Duration),
) -> Report {
    let start = Instant::now();
    let mut input = Vec::with_capacity(4096);
    let mut bytes = 0u64;
    let mut i = 0u64;
    while i < options.iterations {
        if options
            .max_time
            .is_some_and(|t| i.is_multiple_of(64) && start.elapsed() >= t)
        {
            break;
        }
        let mut rng = Rng::for_iteration(options.seed, i);
        input.clear();
        target.generate(&mut rng, &mut input);
        bytes += input.len() as u64;
        let r = run_one(target, &input);
        i += 1;
        if let Err(kind) = r {
            let file = options.crash_dir.as_ref().and_then(|d| {
                let p = d.join(format!(
                    "{}-seed{}-iter{}.bin",
                    target.name(),
                    options.seed,
                    i - 1
                ));
                std::fs::create_dir_all(d).ok()?;
                std::fs::write(&p, &input).ok()?;
                Some(p)
            });
            return Report {
                target: target.name(),
                inputs: i,
                bytes,
                elapsed: start.elapsed(),
                failure: Some(Failure {
                    target: target.name(),
                    seed: options.seed,
                    iteration: i - 1,
                    kind,
                    input: input.clone(),
                    file,
                }),
            };
        }
        if options.progress_every > 0 && i.is_multiple_of(options.progress_every) {
            progress(i, start.elapsed());
        }
    }
    Report {
        target: target.name(),
        inputs: i,
        bytes,
        elapsed: start.elapsed(),
        failure: None,
    }
}

/// The input of iteration `iteration` of a run seeded `seed` (to reproduce without a file).
pub fn regenerate(target: &mut dyn Target, seed: u64, iteration: u64) -> Vec<u8> {
    let mut out = Vec::new();
    target.generate(&mut Rng::for_iteration(seed, iteration), &mut out);
    out
}
