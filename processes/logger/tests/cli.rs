//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the logger (no bus is opened).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-logger");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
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
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--tf-hz", "1001"], "--tf-hz");
    check::usage_error(
        EXE,
        &["--compression-threads", "9"],
        "--compression-threads",
    );
    check::usage_error(EXE, &["--chunk-kib", "2"], "--chunk-kib");
    check::usage_error(EXE, &["--flush-ms", "5"], "--flush-ms");
    check::usage_error(EXE, &["--idle-ms", "0"], "--idle-ms");
    check::usage_error(EXE, &["--duration-s", "0"], "--duration-s");
    check::usage_error(EXE, &["--duration-s", "-1"], "--duration-s");
    check::usage_error(EXE, &["--rt-priority", "100"], "--rt-priority");
    check::usage_error(EXE, &["-o"], "--output");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}
