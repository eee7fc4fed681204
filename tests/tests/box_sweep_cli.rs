//! `artemis-box-sweep`'s command line (clap): `--help` exits 0 and lists the options, bad
//! values are usage errors (exit 2) naming the option, and a scene it cannot vary is refused by
//! name before any run starts. Nothing here walks (the lockstep box-field test does, through
//! the same `artemis_integration::crossing`).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-box-sweep");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "--scene",
            "--seeds",
            "--heights",
            "--runs",
            "--jobs",
            "--vx",
            "--seconds",
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--heights", "0.03,0.02"], "--heights");
    check::usage_error(EXE, &["--heights", "0.02"], "--heights");
    check::usage_error(EXE, &["--seeds", "5-2"], "--seeds");
    check::usage_error(EXE, &["--seeds", "a,b"], "--seeds");
    check::usage_error(EXE, &["--vx", "-0.2"], "--vx");
    check::usage_error(EXE, &["--seconds", "1"], "--seconds");
    check::usage_error(EXE, &["--jobs", "0"], "--jobs");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}

#[test]
fn a_scene_without_boxes_to_vary_or_missing_is_refused_by_name() {
    let out = check::run(EXE, &["--scene", "flat", "--seeds", "1-2"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--scene flat") && err.contains("random_boxes"),
        "{err}"
    );
    let out = check::run(EXE, &["--scene", "no-such-scene"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no-such-scene") && err.contains("cannot read"),
        "{err}"
    );
}
