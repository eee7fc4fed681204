//! The command line (clap): `--help` and `--list` exit 0, usage errors exit 2 naming the
//! option, a short run exits 0, `--replay` runs a saved input (the runner's failure path and
//! its replay are tested in tests/targets.rs).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-fuzz");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

#[test]
fn help_and_list_exit_0() {
    check::help_lists(
        EXE,
        &["--help"],
        &["TARGET", "--iterations", "--seed", "--replay", "--list"],
    );
    check::help_lists(EXE, &["--list", "--root", ROOT], artemis_fuzz::TARGET_NAMES);
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["bear-stream", "--iterations", "x"], "--iterations");
    check::usage_error(EXE, &["bear-stream", "--seed", "-1"], "--seed");
    check::usage_error(EXE, &["bear-stream", "--max-time", "0"], "--max-time");
    check::usage_error(EXE, &["no-such-target"], "no-such-target");
    check::usage_error(EXE, &[], "TARGET");
    check::usage_error(
        EXE,
        &["mip-stream", "--replay", "f", "--iterations", "3"],
        "--replay",
    );
}

#[test]
fn a_short_run_exits_0_and_a_saved_input_replays() {
    let o = check::run(
        EXE,
        &[
            "mip-stream",
            "--iterations",
            "500",
            "--seed",
            "4",
            "--root",
            ROOT,
        ],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(
        out.contains("mip-stream: seed 4 inputs 500 ") && out.contains("failures 0"),
        "{out}"
    );
    // The scene input that found the 0 m flat top now replays as passing: it is refused
    // with an error naming the file.
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("scene.toml");
    std::fs::write(
        &f,
        "[[slope]]\nangle_deg = 5.5e-324\nstart_x = 1\nlength = 3\nwidth = 2\nplateau = 1\n",
    )
    .unwrap();
    let o = check::run(
        EXE,
        &[
            "scene-toml",
            "--replay",
            f.to_str().unwrap(),
            "--root",
            ROOT,
        ],
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // A missing replay file is exit 1, naming it.
    let o = check::run(
        EXE,
        &["hw-toml", "--replay", "/nonexistent/x.bin", "--root", ROOT],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("/nonexistent/x.bin"), "{err}");
}
