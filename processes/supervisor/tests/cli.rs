//! The command line of `artemis` (clap): `--help` exits 0 and lists every subcommand and
//! option, global options go anywhere, and usage errors exit 2 naming the option. No daemon is
//! started here.

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis");
const NO_RUN_DIR: &str = "/nonexistent/artemis-cli-test-run-dir";

#[test]
fn help_exits_0_and_lists_the_subcommands_and_options() {
    let top = [
        "up",
        "status",
        "kill",
        "restart",
        "rearm",
        "command",
        "gantry",
        "reset",
        "down",
        "--run-dir",
        "--config-dir",
        "ARTEMIS_RUN_DIR",
    ];
    check::help_lists(EXE, &["--help"], &top);
    check::help_lists(EXE, &["help"], &top);
    check::help_lists(
        EXE,
        &["up", "--help"],
        &[
            "--profile",
            "--lockstep",
            "--scene",
            "--quiet",
            "[default: sim]",
        ],
    );
    check::help_lists(EXE, &["status", "--help"], &["--json"]);
    check::help_lists(
        EXE,
        &["kill", "--help"],
        &["PROCESS", "--signal", "[default: KILL]"],
    );
    check::help_lists(EXE, &["restart", "--help"], &["PROCESS"]);
    check::help_lists(
        EXE,
        &["rearm", "--help"],
        &["--mode", "stand", "passive", "none"],
    );
    check::help_lists(EXE, &["down", "--help"], &["--json"]);
    check::help_lists(
        EXE,
        &["gantry", "--help"],
        &["on", "off", "height", "[H]", "--json"],
    );
    check::help_lists(EXE, &["reset", "--help"], &["--json", "hardware"]);
}

#[test]
fn usage_errors_exit_2_naming_the_option() {
    check::usage_error(EXE, &[], "Usage");
    check::usage_error(EXE, &["frobnicate"], "frobnicate");
    check::usage_error(EXE, &["kill"], "PROCESS");
    check::usage_error(EXE, &["restart"], "PROCESS");
    check::usage_error(EXE, &["--run-dir"], "--run-dir");
    check::usage_error(EXE, &["status", "--config-dir"], "--config-dir");
    check::usage_error(EXE, &["rearm", "--mode", "walk"], "--mode");
    check::usage_error(EXE, &["kill", "sim", "--signal"], "--signal");
    check::usage_error(EXE, &["up", "--json"], "--json");
    check::usage_error(EXE, &["gantry"], "ACTION");
    check::usage_error(EXE, &["gantry", "up"], "up");
    check::usage_error(EXE, &["gantry", "height"], "height");
    check::usage_error(EXE, &["gantry", "on", "2.0"], "takes no height");
    check::usage_error(EXE, &["gantry", "height", "nan"], "H");
    check::usage_error(EXE, &["up", "--profile"], "--profile");
    check::usage_error(
        EXE,
        &[
            "--config-dir",
            "/nonexistent/artemis-config",
            "up",
            "--scene",
            "nosuch",
        ],
        "--scene",
    );
    check::usage_error(
        EXE,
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
        let o = check::run(EXE, args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("no supervisor is running"),
            "{args:?}"
        );
    }
}
