//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the emulator (no pty is opened).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_bear-emulator");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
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
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--drop", "2"], "--drop");
    check::usage_error(EXE, &["--corrupt", "0.5:999"], "--corrupt");
    check::usage_error(EXE, &["--ids", "1,x"], "--ids");
    check::usage_error(EXE, &["--mode", "4"], "--mode");
    check::usage_error(EXE, &["--error-bits", "3"], "--error-bits");
    check::usage_error(EXE, &["--delay-us", "soon"], "--delay-us");
    check::usage_error(EXE, &["--ids", "1", "--sensors", "1"], "--sensors");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}
