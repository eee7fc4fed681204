//! The command line (clap): `--help` exits 0 and lists the subcommands and options; a bad
//! value or an unknown option is a usage error, exit 2, naming it. Nothing here joins the bus.

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-bus-probe");

#[test]
fn help_exits_0_and_lists_the_subcommands_and_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "sub",
            "pub",
            "push",
            "--bus-prefix",
            "--skew-layout",
            "--latency",
            "--rt-priority",
            "--rt-lock-memory",
            "--rt-cpus",
        ],
    );
    check::help_lists(
        EXE,
        &["sub", "--help"],
        &["SERVICE", "--count", "joint_state"],
    );
    check::help_lists(EXE, &["push", "--help"], &["BODY", "FX", "DURATION"]);
    check::help_lists(EXE, &["--version"], &["artemis-bus-probe"]);
}

#[test]
fn bad_arguments_exit_2_naming_what_is_wrong() {
    check::usage_error(EXE, &["sub", "joint_stat"], "joint_stat");
    check::usage_error(EXE, &["sub", "imu", "--count", "many"], "--count");
    check::usage_error(EXE, &["pub"], "SERVICE");
    check::usage_error(EXE, &["--prefix", "x_", "sub", "imu"], "--prefix");
    check::usage_error(EXE, &["--rt-priority", "0", "sub", "imu"], "--rt-priority");
    check::usage_error(EXE, &["push", "body", "1", "2"], "DURATION");
    check::usage_error(EXE, &["push", "body", "x", "0", "0", "0.1"], "FX");
    check::usage_error(EXE, &["frobnicate"], "frobnicate");
}
