//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the safety process (no config or bus is opened).

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_artemis-safety"))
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
        "--config",
        "--bus-prefix",
        "--urdf",
        "--lockstep",
        "--idle-ms",
        "--command-wait-us",
        "--no-self-collision",
        "config/safety.toml",
    ] {
        assert!(out.contains(option), "{option} missing from --help: {out}");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    usage_error(&["--idle-ms", "0"], "--idle-ms");
    usage_error(&["--idle-ms", "1001"], "--idle-ms");
    usage_error(&["--command-wait-us", "100001"], "--command-wait-us");
    usage_error(&["--command-wait-us", "-5"], "--command-wait-us");
    usage_error(&["--config"], "--config");
    usage_error(&["--frobnicate"], "--frobnicate");
}
