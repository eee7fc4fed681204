//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the emulator (no pty is opened).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_cv7-emulator");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "--base-rate",
            "--link",
            "--seed",
            "--stall",
            "--drop",
            "--corrupt",
            "--garbage",
            "--nack-field",
            "--silent",
            "1000",
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--drop", "2"], "--drop");
    check::usage_error(EXE, &["--corrupt", "x"], "--corrupt");
    check::usage_error(EXE, &["--nack-field", "zz"], "--nack-field");
    check::usage_error(EXE, &["--base-rate", "0"], "--base-rate");
    check::usage_error(EXE, &["--seed", "-3"], "--seed");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}
