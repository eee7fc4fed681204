//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the emulator (no pty is opened).

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bear-emulator"))
        .args(args)
        .output()
        .unwrap()
}

fn usage_error(args: &[&str], option: &str) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(option), "{args:?}: {err}");
}

#[test]
fn help_exits_0_and_lists_the_options() {
    let o = run(&["--help"]);
    assert_eq!(o.status.code(), Some(0));
    let out = String::from_utf8_lossy(&o.stdout);
    for option in [
        "--ids",
        "--sensors",
        "--mode",
        "--link",
        "--seed",
        "--missing",
        "--drop",
        "--corrupt",
        "--wrong-id",
        "--delay",
        "--delay-us",
        "--stutter",
        "--stutter-us",
        "--garbage",
        "--error-bits",
    ] {
        assert!(out.contains(option), "{option} missing from --help: {out}");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    usage_error(&["--drop", "2"], "--drop");
    usage_error(&["--corrupt", "0.5:999"], "--corrupt");
    usage_error(&["--ids", "1,x"], "--ids");
    usage_error(&["--mode", "4"], "--mode");
    usage_error(&["--error-bits", "3"], "--error-bits");
    usage_error(&["--delay-us", "soon"], "--delay-us");
    usage_error(&["--ids", "1", "--sensors", "1"], "--sensors");
    usage_error(&["--frobnicate"], "--frobnicate");
}
