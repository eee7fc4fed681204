//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the logger (no bus is opened).

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_artemis-logger"))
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
        "--output",
        "-o",
        "--bus-prefix",
        "--urdf",
        "--no-tf",
        "--tf-hz",
        "--compression-threads",
        "--chunk-kib",
        "--flush-ms",
        "--idle-ms",
        "--duration-s",
        "--rt-priority",
    ] {
        assert!(out.contains(option), "{option} missing from --help: {out}");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    usage_error(&["--tf-hz", "1001"], "--tf-hz");
    usage_error(&["--compression-threads", "9"], "--compression-threads");
    usage_error(&["--chunk-kib", "2"], "--chunk-kib");
    usage_error(&["--flush-ms", "5"], "--flush-ms");
    usage_error(&["--idle-ms", "0"], "--idle-ms");
    usage_error(&["--duration-s", "0"], "--duration-s");
    usage_error(&["--duration-s", "-1"], "--duration-s");
    usage_error(&["--rt-priority", "100"], "--rt-priority");
    usage_error(&["-o"], "--output");
    usage_error(&["--frobnicate"], "--frobnicate");
}
