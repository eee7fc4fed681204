//! Short fuzz runs of every target (the long runs are in docs/RELIABILITY.md), and the runner's
//! own behaviour: a planted panic or property failure is caught, reported with its seed and
//! iteration, written to a file and reproduced from it.

use std::path::Path;

use artemis_fuzz::{FailureKind, Rng, RunOptions, Target};

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// Runs `n` inputs of `name` and fails with the runner's report if any input fails.
fn short_run(name: &str, n: u64) {
    let mut t = artemis_fuzz::target(root(), name).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let options = RunOptions {
        seed: 0x7E57,
        iterations: n,
        max_time: None,
        crash_dir: Some(dir.path().to_owned()),
        progress_every: 0,
    };
    let r = artemis_fuzz::fuzz(t.as_mut(), &options, |_, _| {});
    if let Some(f) = &r.failure {
        // Keep the input where a developer can replay it.
        let keep = std::env::temp_dir().join(format!("{name}-failure.bin"));
        std::fs::write(&keep, &f.input).unwrap();
        panic!("{f} (kept at {})", keep.display());
    }
    assert_eq!(r.inputs, n);
    assert!(r.bytes > 0);
}

#[test]
fn bear_stream() {
    short_run("bear-stream", 50_000);
}

#[test]
fn mip_stream() {
    short_run("mip-stream", 50_000);
}

#[test]
fn controller_toml() {
    short_run("controller-toml", 10_000);
}

#[test]
fn wbc_toml() {
    short_run("wbc-toml", 10_000);
}

#[test]
fn safety_toml() {
    short_run("safety-toml", 10_000);
}

#[test]
fn estimation_toml() {
    short_run("estimation-toml", 20_000);
}

#[test]
fn sim_toml() {
    short_run("sim-toml", 20_000);
}

#[test]
fn hw_toml() {
    short_run("hw-toml", 20_000);
}

#[test]
fn launch_toml() {
    short_run("launch-toml", 20_000);
}

#[test]
fn scene_toml() {
    short_run("scene-toml", 20_000);
}

#[test]
fn actuators_toml() {
    short_run("actuators-toml", 20_000);
}

#[test]
fn operator() {
    short_run("operator", 50_000);
}

/// About 30 000 controller ticks (each input is a sequence of up to 220 joint states).
#[test]
fn controller() {
    short_run("controller", 300);
}

#[test]
fn every_listed_target_builds_and_generates_distinct_inputs() {
    let all = artemis_fuzz::all_targets(root()).unwrap();
    let names: Vec<&str> = all.iter().map(|t| t.name()).collect();
    assert_eq!(names, artemis_fuzz::TARGET_NAMES);
    for mut t in all {
        let a = artemis_fuzz::regenerate(t.as_mut(), 3, 0);
        let b = artemis_fuzz::regenerate(t.as_mut(), 3, 1);
        assert_eq!(
            a,
            artemis_fuzz::regenerate(t.as_mut(), 3, 0),
            "{}",
            t.name()
        );
        assert_ne!(a, b, "{}", t.name());
    }
}

/// A target with a planted bug: panics on inputs starting with 0xAA, and "violates a
/// property" on inputs starting with 0xBB.
struct Planted;

impl Target for Planted {
    fn name(&self) -> &'static str {
        "planted"
    }
    fn describe(&self) -> &'static str {
        "test double"
    }
    fn generate(&mut self, rng: &mut Rng, out: &mut Vec<u8>) {
        out.push(rng.byte());
    }
    fn run(&mut self, input: &[u8]) -> Result<(), String> {
        match input.first() {
            Some(0xAA) => {
                let v: Vec<u8> = Vec::new();
                let _ = v[input.len() + 1];
                Ok(())
            }
            Some(0xBB) => Err("0xBB is not allowed".into()),
            _ => Ok(()),
        }
    }
}

#[test]
fn a_panic_is_caught_reported_written_and_replayed() {
    let dir = tempfile::tempdir().unwrap();
    let options = RunOptions {
        seed: 9,
        iterations: 100_000,
        max_time: None,
        crash_dir: Some(dir.path().to_owned()),
        progress_every: 0,
    };
    let r = artemis_fuzz::fuzz(&mut Planted, &options, |_, _| {});
    let f = r.failure.expect("one input in 256 is planted");
    assert_eq!(r.inputs, f.iteration + 1, "the run stops at the failure");
    let first = f.input[0];
    match &f.kind {
        FailureKind::Panic(m) => {
            assert_eq!(first, 0xAA);
            assert!(
                m.contains("index out of bounds") && m.contains("targets.rs"),
                "{m}"
            );
        }
        FailureKind::Property(m) => {
            assert_eq!(first, 0xBB);
            assert_eq!(m, "0xBB is not allowed");
        }
    }
    let file = f.file.clone().unwrap();
    assert_eq!(std::fs::read(&file).unwrap(), f.input);
    let shown = f.to_string();
    assert!(
        shown.contains("seed 9") && shown.contains(&format!("iteration {}", f.iteration)),
        "{shown}"
    );
    assert!(shown.contains("--replay"), "{shown}");
    // The same input again, from the file and from (seed, iteration).
    assert_eq!(
        artemis_fuzz::run_one(&mut Planted, &f.input),
        Err(f.kind.clone())
    );
    assert_eq!(
        artemis_fuzz::regenerate(&mut Planted, 9, f.iteration),
        f.input
    );
    // A clean input passes.
    assert_eq!(artemis_fuzz::run_one(&mut Planted, &[0]), Ok(()));
}

/// Every input that once failed (`regressions/TARGET/*`, each committed with its fix)
/// passes its target.
#[test]
fn saved_failing_inputs_pass() {
    let dir = root().join("tools/fuzz/regressions");
    let mut n = 0;
    for t in std::fs::read_dir(&dir).unwrap() {
        let t = t.unwrap().path();
        let name = t.file_name().unwrap().to_str().unwrap().to_owned();
        let mut target = artemis_fuzz::target(root(), &name).unwrap();
        for f in std::fs::read_dir(&t).unwrap() {
            let f = f.unwrap().path();
            let input = std::fs::read(&f).unwrap();
            assert_eq!(
                artemis_fuzz::run_one(target.as_mut(), &input),
                Ok(()),
                "{}",
                f.display()
            );
            n += 1;
        }
    }
    assert!(n > 0, "no saved inputs in {}", dir.display());
}
