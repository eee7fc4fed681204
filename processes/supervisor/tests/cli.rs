//! The command line of `artemis` (clap): `--help` exits 0 and lists every subcommand and
//! option, global options go anywhere, and usage errors exit 2 naming the option. No daemon is
//! started here.

use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_artemis");
const NO_RUN_DIR: &str = "/nonexistent/artemis-cli-test-run-dir";

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn help_lists(args: &[&str], items: &[&str]) {
    let o = run(args);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{args:?}");
    for i in items {
        assert!(out.contains(i), "{args:?}: {i} missing from {out}");
    }
}

fn usage_error(args: &[&str], option: &str) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(option), "{args:?}: {option} not in {err}");
}

#[test]
fn help_exits_0_and_lists_the_subcommands_and_options() {
    let top = [
        "up",
        "status",
        "kill",
        "restart",
        "rearm",
        "command",
        "down",
        "--run-dir",
        "--config-dir",
        "ARTEMIS_RUN_DIR",
    ];
    help_lists(&["--help"], &top);
    help_lists(&["help"], &top);
    help_lists(
        &["up", "--help"],
        &[
            "--profile",
            "--lockstep",
            "--scene",
            "--quiet",
            "[default: sim]",
        ],
    );
    help_lists(&["status", "--help"], &["--json"]);
    help_lists(
        &["kill", "--help"],
        &["PROCESS", "--signal", "[default: KILL]"],
    );
    help_lists(&["restart", "--help"], &["PROCESS"]);
    help_lists(
        &["rearm", "--help"],
        &["--mode", "stand", "passive", "none"],
    );
    help_lists(&["down", "--help"], &["--json"]);
}

#[test]
fn usage_errors_exit_2_naming_the_option() {
    usage_error(&[], "Usage");
    usage_error(&["frobnicate"], "frobnicate");
    usage_error(&["kill"], "PROCESS");
    usage_error(&["restart"], "PROCESS");
    usage_error(&["--run-dir"], "--run-dir");
    usage_error(&["status", "--config-dir"], "--config-dir");
    usage_error(&["rearm", "--mode", "walk"], "--mode");
    usage_error(&["kill", "sim", "--signal"], "--signal");
    usage_error(&["up", "--json"], "--json");
    usage_error(&["up", "--profile"], "--profile");
    usage_error(
        &[
            "--config-dir",
            "/nonexistent/artemis-config",
            "up",
            "--scene",
            "nosuch",
        ],
        "--scene",
    );
    usage_error(
        &["status", "--run-dir", NO_RUN_DIR, "--run-dir", NO_RUN_DIR],
        "--run-dir",
    );
}

#[test]
fn global_options_go_before_or_after_the_subcommand() {
    for args in [
        &["--run-dir", NO_RUN_DIR, "status"][..],
        &["status", "--run-dir", NO_RUN_DIR],
        &[
            "status",
            "--json",
            "--run-dir",
            NO_RUN_DIR,
            "--config-dir",
            "x",
        ],
    ] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("no supervisor is running"),
            "{args:?}"
        );
    }
}
