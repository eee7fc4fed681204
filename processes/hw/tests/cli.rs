//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the hardware process.

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-hardware");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &["--config", "--bus-prefix", "config/hw.toml"],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--config"], "--config");
    check::usage_error(EXE, &["--bus-prefix"], "--bus-prefix");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}
