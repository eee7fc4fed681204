//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the safety process (no config or bus is opened).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-safety");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "--config",
            "--bus-prefix",
            "--urdf",
            "--lockstep",
            "--idle-ms",
            "--command-wait-us",
            "--no-self-collision",
            "config/safety.toml",
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--idle-ms", "0"], "--idle-ms");
    check::usage_error(EXE, &["--idle-ms", "1001"], "--idle-ms");
    check::usage_error(EXE, &["--command-wait-us", "100001"], "--command-wait-us");
    check::usage_error(EXE, &["--command-wait-us", "-5"], "--command-wait-us");
    check::usage_error(EXE, &["--config"], "--config");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}
