//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the analysis (no log is read).

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_artemis-analyze"))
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
        "LOG.mcap",
        "--out",
        "--from",
        "--to",
        "--signed-power",
        "--cot-window",
        "--v-min",
        "--contact-force",
        "--urdf",
        "recover",
    ] {
        assert!(out.contains(option), "{option} missing from --help: {out}");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    usage_error(&["x.mcap", "--from", "-1"], "--from");
    usage_error(&["x.mcap", "--to", "soon"], "--to");
    usage_error(&["x.mcap", "--from", "5", "--to", "2"], "--from");
    usage_error(&["x.mcap", "--cot-window", "inf"], "--cot-window");
    usage_error(&[], "LOG.mcap");
    usage_error(&["recover", "in.mcap"], "OUT.mcap");
    usage_error(&["x.mcap", "--frobnicate"], "--frobnicate");
}

#[test]
fn a_missing_log_is_an_operational_error_exit_1() {
    let o = run(&["/nonexistent/artemis-analyze-test.mcap"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("artemis-analyze-test.mcap"));
}
