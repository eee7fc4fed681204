//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the replay.

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-replay");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &["LOG.mcap", "--config", "--tol", "config/controller.toml"],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["x.mcap", "--tol", "-1"], "--tol");
    check::usage_error(EXE, &["x.mcap", "--tol", "abc"], "--tol");
    check::usage_error(EXE, &["x.mcap", "--config"], "--config");
    check::usage_error(EXE, &[], "LOG.mcap");
    check::usage_error(EXE, &["x.mcap", "--frobnicate"], "--frobnicate");
}
